//! The animation stage of the glTF loader: the file's clips (named animations; unnamed ones
//! together as `default`), the selected clip's channels with their samplers read and checked
//! (key times non-decreasing, value counts matching the interpolation), grouped per node.

use super::anim::{Channel, Interp, Prop};
use super::data::{read_f32, Ctx};
use super::name_or;
use crate::error::Result;
use crate::io::{ClipInfo, LoadOptions};
use gltf::accessor::Dimensions;

/// The selected clip.
pub(super) struct Clip {
    /// Its channels sorted by node (file order kept within a node: later channels win).
    pub channels: Vec<Channel>,
    /// Every clip of the file.
    pub clips: Vec<ClipInfo>,
    /// The index of the selected clip (`None` for none or `all`).
    pub clip: Option<usize>,
    /// The selected channels' last key time.
    pub duration: f32,
}

/// Reads every animation's channels and keeps the clip the options select.
pub(super) fn read_clip(
    ctx: &Ctx,
    doc: &gltf::Document,
    buffers: &[Vec<u8>],
    opts: &LoadOptions,
    targets_of_node: &[usize],
) -> Result<Clip> {
    let groups = clip_groups(doc);
    let clip = pick_clip(ctx, &groups, opts)?;
    let mut per_anim: Vec<Vec<Channel>> = Vec::new();
    for a in doc.animations() {
        let mut chans = Vec::new();
        for (ci, ch) in a.channels().enumerate() {
            let what = format!(
                "animation {} `{}` channel {ci}",
                a.index(),
                name_or(a.name(), "animation", a.index())
            );
            if let Some(c) = read_channel(ctx, buffers, &ch, targets_of_node, &what)? {
                chans.push(c);
            }
        }
        per_anim.push(chans);
    }
    let clips: Vec<ClipInfo> = groups
        .iter()
        .map(|(name, anims)| {
            let chans = anims.iter().flat_map(|&a| &per_anim[a]);
            ClipInfo {
                name: name.clone(),
                duration: chans
                    .clone()
                    .filter_map(|c| c.times.last().copied())
                    .fold(0.0, f32::max),
                channels: chans.count(),
            }
        })
        .collect();
    let mut channels: Vec<Channel> = match clip {
        Some(usize::MAX) => per_anim.into_iter().flatten().collect(),
        Some(c) => groups[c]
            .1
            .iter()
            .flat_map(|&a| std::mem::take(&mut per_anim[a]))
            .collect(),
        None => Vec::new(),
    };
    let duration = channels
        .iter()
        .filter_map(|c| c.times.last().copied())
        .fold(0.0, f32::max);
    let clip = clip.filter(|&c| c != usize::MAX);
    channels.sort_by_key(|c| c.node); // stable: file order kept within a node
    Ok(Clip {
        channels,
        clips,
        clip,
        duration,
    })
}

/// The clips of a file: each named animation is a clip; all unnamed animations together form
/// one clip `default` (exporters such as COLLADA2GLTF write one unnamed animation object per
/// node of a single clip).
fn clip_groups(doc: &gltf::Document) -> Vec<(String, Vec<usize>)> {
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    let mut unnamed: Option<usize> = None;
    for a in doc.animations() {
        match a.name().filter(|n| !n.is_empty()) {
            Some(n) => groups.push((n.to_string(), vec![a.index()])),
            None => match unnamed {
                Some(g) => groups[g].1.push(a.index()),
                None => {
                    unnamed = Some(groups.len());
                    groups.push(("default".to_string(), vec![a.index()]));
                }
            },
        }
    }
    groups
}

/// Decides which clip the options select: by name, then by index; `all` plays every
/// animation of the file together.
fn pick_clip(
    ctx: &Ctx,
    groups: &[(String, Vec<usize>)],
    opts: &LoadOptions,
) -> Result<Option<usize>> {
    let Some(sel) = opts.clip.as_deref() else {
        return Ok((!groups.is_empty()).then_some(0));
    };
    if let Some(i) = groups.iter().position(|g| g.0 == sel) {
        return Ok(Some(i));
    }
    if let Ok(i) = sel.parse::<usize>() {
        if i < groups.len() {
            return Ok(Some(i));
        }
    }
    if sel == "all" {
        return Ok(Some(usize::MAX));
    }
    let names: Vec<String> = groups
        .iter()
        .enumerate()
        .map(|(i, g)| format!("{i} `{}`", g.0))
        .collect();
    Err(ctx.err(format!(
        "no animation clip `{sel}`; the file has {} (or use `all`)",
        if names.is_empty() {
            "none".to_string()
        } else {
            names.join(", ")
        }
    )))
}

/// Reads one animation channel's sampler.
fn read_channel(
    ctx: &Ctx,
    buffers: &[Vec<u8>],
    ch: &gltf::animation::Channel,
    morph_targets_of_node: &[usize],
    what: &str,
) -> Result<Option<Channel>> {
    use gltf::animation::{Interpolation, Property};
    let node = ch.target().node().index();
    let sampler = ch.sampler();
    let (prop, width) = match ch.target().property() {
        Property::Translation => (Prop::Translation, 3),
        Property::Rotation => (Prop::Rotation, 4),
        Property::Scale => (Prop::Scale, 3),
        Property::MorphTargetWeights => (Prop::Weights, morph_targets_of_node[node]),
    };
    if width == 0 {
        return Ok(None);
    }
    let interp = match sampler.interpolation() {
        Interpolation::Step => Interp::Step,
        Interpolation::Linear => Interp::Linear,
        Interpolation::CubicSpline => Interp::Cubic,
    };
    let times = read_f32(
        ctx,
        buffers,
        &sampler.input(),
        &format!("{what} input"),
        &[Dimensions::Scalar],
    )?;
    if times.is_empty() {
        return Err(ctx.err(format!("{what}: sampler has no keys")));
    }
    if let Some(w) = times.windows(2).position(|w| w[1] < w[0]) {
        return Err(ctx.err(format!(
            "{what}: key times decrease at key {} ({} after {})",
            w + 1,
            times[w + 1],
            times[w]
        )));
    }
    let dims: &[Dimensions] = match prop {
        Prop::Translation | Prop::Scale => &[Dimensions::Vec3],
        Prop::Rotation => &[Dimensions::Vec4],
        Prop::Weights => &[Dimensions::Scalar],
    };
    let values = read_f32(
        ctx,
        buffers,
        &sampler.output(),
        &format!("{what} output"),
        dims,
    )?;
    let per_key = if interp == Interp::Cubic { 3 } else { 1 };
    let want = times.len() * per_key * width;
    if values.len() != want {
        return Err(ctx.err(format!(
            "{what}: {} output values for {} keys, expected {want}",
            values.len(),
            times.len()
        )));
    }
    Ok(Some(Channel {
        node: node as u32,
        prop,
        interp,
        times,
        values,
        width,
    }))
}
