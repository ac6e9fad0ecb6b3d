//! Loader tests on the real shared assets and on hostile files written here.

#[path = "loaders_common/mod.rs"]
mod common;

use common::{assets, b64, b64_encode};
use dynray::glam::{Mat4, Quat, Vec3, Vec3A};
use dynray::io::{self, LoadOptions};
use dynray::Error;
use dynray::MotionKind;
use std::path::{Path, PathBuf};

/// (file, triangles per INDEX.md, clips, shortest and longest clip duration, geometry moves).
const GLTF: &[(&str, usize, usize, f32, f32, bool)] = &[
    (
        "khronos_AnimatedMorphCube/AnimatedMorphCube.glb",
        12,
        1,
        4.2,
        4.2,
        true,
    ),
    (
        "khronos_AnimatedMorphSphere/AnimatedMorphSphere.gltf",
        960,
        1,
        7.2,
        7.2,
        true,
    ),
    (
        "khronos_AnimatedTriangle/AnimatedTriangle.gltf",
        1,
        1,
        1.0,
        1.0,
        true,
    ),
    (
        "khronos_BoxAnimated/BoxAnimated.glb",
        254,
        1,
        3.708,
        3.708,
        true,
    ),
    ("khronos_CesiumMan/CesiumMan.glb", 4672, 1, 2.0, 2.0, true),
    (
        "khronos_CesiumMilkTruck/CesiumMilkTruck.glb",
        2856,
        1,
        1.25,
        1.25,
        true,
    ),
    ("khronos_Fox/Fox.glb", 576, 3, 0.708, 3.417, true),
    (
        "khronos_MorphPrimitivesTest/MorphPrimitivesTest.gltf",
        32,
        0,
        0.0,
        0.0,
        false,
    ),
    (
        "khronos_MorphStressTest/MorphStressTest.gltf",
        2412,
        3,
        1.958,
        9.333,
        true,
    ),
    (
        "khronos_RiggedFigure/RiggedFigure.glb",
        256,
        1,
        1.25,
        1.25,
        true,
    ),
    (
        "khronos_RiggedSimple/RiggedSimple.gltf",
        188,
        1,
        2.083,
        2.083,
        true,
    ),
    ("khronos_SimpleMorph/SimpleMorph.gltf", 1, 1, 4.0, 4.0, true),
    ("khronos_SimpleSkin/SimpleSkin.gltf", 8, 1, 5.5, 5.5, true),
    (
        "threejs_RobotExpressive/RobotExpressive.glb",
        3237,
        14,
        0.417,
        3.333,
        true,
    ),
    (
        "threejs_SimpleSkinning/SimpleSkinning.gltf",
        44,
        1,
        0.417,
        0.417,
        true,
    ),
    ("raylib_girl/girl.glb", 561, 2, 1.0, 1.667, true),
    ("raylib_greenman/greenman.glb", 356, 4, 0.167, 2.5, true),
    // Only the camera and the lights move here.
    (
        "bevy_animated_camera_and_light/animated_camera_and_light.glb",
        448,
        4,
        10.417,
        10.417,
        false,
    ),
    (
        "bevy_animations_MoveThemAll/animations.gltf",
        48,
        1,
        20.833,
        20.833,
        true,
    ),
    (
        "bevy_multiple_morph_target_meshes/multiple_morph_target_meshes.gltf",
        3416,
        5,
        1.958,
        9.333,
        true,
    ),
    (
        "godot_mannequiny/mannequiny.glb",
        13832,
        10,
        0.242,
        1.492,
        true,
    ),
    // The composites' INDEX.md counts triangles as drawn (instanced meshes once per node: the
    // stage draws 134,690); the loader's document count takes each mesh primitive once.
    (
        "composite_stage/composite_stage.glb",
        133154,
        1,
        3.708,
        3.708,
        true,
    ),
    (
        "composite_crowd/composite_crowd.glb",
        204830,
        1,
        3.333,
        3.333,
        true,
    ),
];

fn gltf_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            gltf_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "gltf" || e == "glb") {
            out.push(p);
        }
    }
}

#[test]
fn every_shared_gltf_loads_with_index_counts_durations_and_moving_bounds() {
    let dir = assets();
    let mut found = Vec::new();
    gltf_files(&dir, &mut found);
    for f in &found {
        let rel = f
            .strip_prefix(&dir)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        assert!(
            GLTF.iter().any(|g| g.0 == rel),
            "{rel} is not in the test's table: add its INDEX.md figures"
        );
    }
    for &(file, tris, nclips, dmin, dmax, moves) in GLTF {
        let l = io::load(&dir.join(file), &LoadOptions::default())
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(l.info.document_triangles, tris, "{file}: triangles");
        assert_eq!(
            l.info.clips.len(),
            nclips,
            "{file}: clips {:?}",
            l.info.clips
        );
        if nclips > 0 {
            let lo = l
                .info
                .clips
                .iter()
                .map(|c| c.duration)
                .fold(f32::MAX, f32::min);
            let hi = l.info.clips.iter().map(|c| c.duration).fold(0.0, f32::max);
            assert!(
                (lo - dmin).abs() < 1e-3 && (hi - dmax).abs() < 1e-3,
                "{file}: {lo} {hi}"
            );
            assert_eq!(l.scene.time_range().1, l.info.clips[0].duration, "{file}");
        }
        let s = &l.scene;
        let mut f = s.frame();
        let b0 = f.bounds();
        assert!(b0.is_valid(), "{file}: bounds {b0:?}");
        let p0 = f.positions().to_vec();
        let (mut changed, mut moved) = (false, false);
        for k in 0..16 {
            let t = s.time_range().1 * (k as f32 + 0.37) / 16.0;
            s.evaluate(t, &mut f);
            moved |= f.positions() != p0;
            assert!(f.positions().iter().all(|p| p.is_finite()), "{file} at {t}");
            let b = f.bounds();
            assert!(
                b.is_valid() && b.min.is_finite() && b.max.is_finite(),
                "{file}"
            );
            changed |= b.min != b0.min || b.max != b0.max;
        }
        assert_eq!(changed, moves, "{file}: bounds change over time");
        assert_eq!(moved, moves, "{file}: positions change over time");
        assert_eq!(
            s.animation().motion() != MotionKind::Static,
            moves,
            "{file}"
        );
        println!(
            "{file}: {} scene triangles, {} clips, motion {:?}",
            s.triangle_count(),
            nclips,
            s.animation().motion()
        );
    }
}

#[test]
fn clips_are_chosen_by_name_or_index_and_unknown_clips_are_refused() {
    let fox = assets().join("khronos_Fox/Fox.glb");
    let by_name = io::load(
        &fox,
        &LoadOptions {
            clip: Some("Walk".into()),
            fps: None,
        },
    )
    .unwrap();
    let by_index = io::load(
        &fox,
        &LoadOptions {
            clip: Some("1".into()),
            fps: None,
        },
    )
    .unwrap();
    assert_eq!(by_name.info.clip, Some(1));
    assert_eq!(by_index.info.clip, Some(1));
    assert!((by_name.scene.time_range().1 - 0.708).abs() < 1e-3);
    let err = io::load(
        &fox,
        &LoadOptions {
            clip: Some("Dance".into()),
            fps: None,
        },
    )
    .unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("Fox.glb") && msg.contains("Dance") && msg.contains("Survey"),
        "{msg}"
    );
}

/// The animated camera of the bevy scene comes from the file and moves.
#[test]
fn file_cameras_are_used_and_animated() {
    let p = assets().join("bevy_animated_camera_and_light/animated_camera_and_light.glb");
    let l = io::load(
        &p,
        &LoadOptions {
            clip: Some("CameraAnimation".into()),
            fps: None,
        },
    )
    .unwrap();
    let (a, b) = (l.scene.camera().at(0.0), l.scene.camera().at(5.0));
    assert!(a.eye.is_finite() && b.eye.is_finite());
    assert!(a.eye.distance(b.eye) > 1e-3, "{a:?} {b:?}");
}

/// SimpleSkin: joint matrices built by hand from the file's numbers (decoded here, not by the
/// library), skinning `Σ w·(G(joint)·IBM)·p` computed independently.
#[test]
fn simple_skin_matches_a_hand_computation() {
    let path = assets().join("khronos_SimpleSkin/SimpleSkin.gltf");
    let text = std::fs::read_to_string(&path).unwrap();
    let uris: Vec<&str> = text
        .split("\"uri\"")
        .skip(1)
        .map(|s| {
            let s = &s[s.find("base64,").unwrap() + 7..];
            &s[..s.find('"').unwrap()]
        })
        .collect();
    let bufs: Vec<Vec<u8>> = uris.iter().map(|u| b64(u)).collect();
    let f32s = |b: &[u8], off: usize, n: usize| -> Vec<f32> {
        (0..n)
            .map(|i| f32::from_le_bytes(b[off + 4 * i..off + 4 * i + 4].try_into().unwrap()))
            .collect()
    };
    // Layout from the file: buffer 0 = indices (48 B) + positions; buffer 1 = joints (u16x4,
    // stride 16) then weights at 160; buffer 2 = two inverse bind matrices; buffer 3 = 12 key
    // times then 12 rotations.
    let pos = f32s(&bufs[0], 48, 30);
    let joints: Vec<[u16; 4]> = (0..10)
        .map(|v| {
            let o = v * 16;
            [0, 1, 2, 3].map(|c| u16::from_le_bytes([bufs[1][o + 2 * c], bufs[1][o + 2 * c + 1]]))
        })
        .collect();
    let weights: Vec<f32> = (0..10)
        .flat_map(|v| f32s(&bufs[1], 160 + v * 16, 4))
        .collect();
    let ibm: Vec<Mat4> = (0..2)
        .map(|j| Mat4::from_cols_slice(&f32s(&bufs[2], 64 * j, 16)))
        .collect();
    let times = f32s(&bufs[3], 0, 12);
    let rots = f32s(&bufs[3], 48, 48);
    let scene = io::load_scene(&path, &LoadOptions::default()).unwrap();
    let mut frame = scene.frame();
    for &t in &[0.0f32, 0.5, 1.25, 2.0, 3.3, 5.5, 7.0] {
        // Hand sampling of the rotation channel (LINEAR → slerp), clamped.
        let k = times.iter().rposition(|&x| x <= t).unwrap_or(0);
        let q = |i: usize| {
            Quat::from_xyzw(
                rots[4 * i],
                rots[4 * i + 1],
                rots[4 * i + 2],
                rots[4 * i + 3],
            )
        };
        let r = if k + 1 >= times.len() {
            q(times.len() - 1)
        } else {
            // The spec slerps unit quaternions: the file's keys are rounded (0.707), so they
            // are normalised before the slerp, not after.
            q(k).normalize().slerp(
                q(k + 1).normalize(),
                (t - times[k]) / (times[k + 1] - times[k]),
            )
        }
        .normalize();
        // Node 0 (mesh, identity) → node 1 (joint 0, translation (0,1,0)) → node 2 (joint 1).
        let g1 = Mat4::from_translation(Vec3::new(0.0, 1.0, 0.0));
        let g2 = g1 * Mat4::from_quat(r);
        let jm = [g1 * ibm[0], g2 * ibm[1]];
        scene.evaluate(t, &mut frame);
        for v in 0..10 {
            let p = Vec3::new(pos[3 * v], pos[3 * v + 1], pos[3 * v + 2]);
            let w = &weights[4 * v..4 * v + 4];
            let sum: f32 = w.iter().sum();
            let mut want = Vec3::ZERO;
            for c in 0..4 {
                if w[c] > 0.0 {
                    want += jm[joints[v][c] as usize].transform_point3(p) * (w[c] / sum);
                }
            }
            let got = frame.positions()[v];
            assert!(
                (Vec3::from(got) - want).length() < 1e-5,
                "t={t} vertex {v}: got {got}, want {want}"
            );
        }
    }
}

/// AnimatedMorphCube: positions are `base + Σ wₖ(t)·δₖ`, with the weights sampled by hand and
/// the accessors decoded by the `gltf` crate's own readers (independent of ours).
#[test]
fn animated_morph_cube_interpolates_targets() {
    let path = assets().join("khronos_AnimatedMorphCube/AnimatedMorphCube.glb");
    let bytes = std::fs::read(&path).unwrap();
    let g = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = g.blob.clone().unwrap();
    let get = |_b: gltf::Buffer| Some(&blob[..]);
    let node = g.nodes().find(|n| n.mesh().is_some()).unwrap();
    let m = Mat4::from_cols_array_2d(&node.transform().matrix());
    let mesh = node.mesh().unwrap();
    let prim = mesh.primitives().next().unwrap();
    let r = prim.reader(get);
    let base: Vec<[f32; 3]> = r.read_positions().unwrap().collect();
    let deltas: Vec<Vec<[f32; 3]>> = r
        .read_morph_targets()
        .map(|(p, _, _)| p.unwrap().collect())
        .collect();
    assert_eq!(deltas.len(), 2);
    let anim = g.animations().next().unwrap();
    let ch = anim.channels().next().unwrap();
    let cr = ch.reader(get);
    let times: Vec<f32> = cr.read_inputs().unwrap().collect();
    let w: Vec<f32> = match cr.read_outputs().unwrap() {
        gltf::animation::util::ReadOutputs::MorphTargetWeights(w) => w.into_f32().collect(),
        _ => panic!("expected weights"),
    };
    let scene = io::load_scene(&path, &LoadOptions::default()).unwrap();
    let mut frame = scene.frame();
    let mut moved = 0;
    for i in 0..=20 {
        let t = 4.2 * i as f32 / 20.0 + 0.013;
        let k = times
            .iter()
            .rposition(|&x| x <= t)
            .unwrap_or(0)
            .min(times.len() - 2);
        let s = ((t - times[k]) / (times[k + 1] - times[k])).clamp(0.0, 1.0);
        let wt = |j: usize| w[2 * k + j] + (w[2 * (k + 1) + j] - w[2 * k + j]) * s;
        scene.evaluate(t, &mut frame);
        for v in 0..base.len() {
            let want = m.transform_point3(
                Vec3::from(base[v])
                    + Vec3::from(deltas[0][v]) * wt(0)
                    + Vec3::from(deltas[1][v]) * wt(1),
            );
            let got = Vec3::from(frame.positions()[v]);
            assert!((got - want).length() < 1e-5, "t={t} v={v}: {got} vs {want}");
            if (want - m.transform_point3(Vec3::from(base[v]))).length() > 1e-3 {
                moved += 1;
            }
        }
    }
    assert!(moved > 0, "the morph must move some vertices");
}

#[test]
fn horse_gallop_sequence_loads_with_constant_connectivity() {
    let dir = assets().join("seq_horse_gallop");
    let t0 = std::time::Instant::now();
    let l = io::load(
        &dir,
        &LoadOptions {
            clip: None,
            fps: Some(24.0),
        },
    )
    .unwrap();
    println!("horse: 48 frames loaded in {:.2?}", t0.elapsed());
    let s = &l.scene;
    assert_eq!(s.triangle_count(), 16_843);
    assert_eq!(s.animation().vertex_count(), 8_431);
    assert_eq!(l.info.frames, Some(48));
    assert_eq!(s.frame_count(), 48);
    assert_eq!(s.animation().motion(), MotionKind::Incoherent);
    let mut f = s.frame();
    let b0 = f.bounds();
    s.evaluate(s.frame_time(20), &mut f);
    assert!(f.bounds().is_valid() && f.bounds().min != b0.min);
    // Pattern and glob forms select subsets in frame order.
    let pat = io::load(&dir.join("000#.obj"), &LoadOptions::default()).unwrap();
    assert_eq!(pat.info.frames, Some(9));
    let glob = io::load(&dir.join("001?.obj"), &LoadOptions::default()).unwrap();
    assert_eq!(glob.info.frames, Some(10));
    // Keys interpolate: frame 1 of the 0001.. pattern equals file 0002.
    let f2 = io::obj::read(&dir.join("0002.obj")).unwrap();
    let mut fr = pat.scene.frame();
    pat.scene.evaluate(pat.scene.frame_time(1), &mut fr);
    assert_eq!(fr.positions(), f2.positions);
}

#[test]
fn a_sequence_frame_with_other_connectivity_is_refused_by_name() {
    let dir = assets().join("seq_horse_gallop");
    let tmp = tempfile::tempdir().unwrap();
    for i in 1..=4 {
        let text = std::fs::read_to_string(dir.join(format!("{i:04}.obj"))).unwrap();
        let text = if i == 3 {
            // Rotate the first face's corners: same vertices, different connectivity.
            let mut lines: Vec<String> = text.lines().map(String::from).collect();
            let k = lines.iter().position(|l| l.starts_with("f ")).unwrap();
            let parts: Vec<&str> = lines[k].split_whitespace().collect();
            lines[k] = format!("f {} {} {}", parts[2], parts[1], parts[3]);
            lines.join("\n")
        } else {
            text
        };
        std::fs::write(tmp.path().join(format!("frame_{i:04}.obj")), text).unwrap();
    }
    let err = io::load(&tmp.path().join("frame_####.obj"), &LoadOptions::default()).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("frame_0003.obj") && msg.contains("frame 2"),
        "{msg}"
    );
    assert!(msg.contains("connectivity"), "{msg}");
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// A one-triangle glTF with an embedded buffer: 3 float positions then the given u16 indices.
fn tri_gltf(
    indices: &[u16],
    extra_root: &str,
    mode: u32,
    pos_override: Option<[f32; 9]>,
) -> String {
    let pos = pos_override.unwrap_or([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let mut b: Vec<u8> = pos.iter().flat_map(|f| f.to_le_bytes()).collect();
    for i in indices {
        b.extend(i.to_le_bytes());
    }
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    format!(
        r#"{{"asset":{{"version":"2.0"}},{extra_root}"scenes":[{{"nodes":[0]}}],"scene":0,
        "nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"mode":{mode}}}]}}],
        "buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},
                       {{"buffer":0,"byteOffset":36,"byteLength":{}}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}},
                     {{"bufferView":1,"componentType":5123,"count":{},"type":"SCALAR"}}]}}"#,
        b.len(),
        b64_encode(&b),
        indices.len() * 2,
        indices.len()
    )
}

fn expect_err(path: &Path, needles: &[&str]) -> Error {
    let e = io::load(path, &LoadOptions::default()).expect_err("must be refused");
    let msg = e.to_string();
    for n in needles {
        assert!(msg.contains(n), "error `{msg}` should mention `{n}`");
    }
    e
}

#[test]
fn hostile_gltf_inputs_give_typed_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    // Sanity: the generator makes a valid file.
    let ok = write(d, "ok.gltf", tri_gltf(&[0, 1, 2], "", 4, None).as_bytes());
    assert_eq!(
        io::load_scene(&ok, &LoadOptions::default())
            .unwrap()
            .triangle_count(),
        1
    );
    // Index values beyond the vertex count.
    let p = write(d, "idx.gltf", tri_gltf(&[0, 1, 7], "", 4, None).as_bytes());
    expect_err(&p, &["idx.gltf", "index 2 is 7"]);
    // Non-finite positions.
    let p = write(
        d,
        "nan.gltf",
        tri_gltf(
            &[0, 1, 2],
            "",
            4,
            Some([0.0, f32::NAN, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
        )
        .as_bytes(),
    );
    expect_err(&p, &["nan.gltf", "not finite"]);
    // Accessor beyond its buffer view (count too large).
    let s = tri_gltf(&[0, 1, 2], "", 4, None)
        .replace(r#""count":3,"type":"VEC3""#, r#""count":300,"type":"VEC3""#);
    let p = write(d, "count.gltf", s.as_bytes());
    expect_err(&p, &["count.gltf", "exceed"]);
    // Buffer view offset beyond the buffer.
    let s = tri_gltf(&[0, 1, 2], "", 4, None).replace(r#""byteOffset":36"#, r#""byteOffset":4000"#);
    let p = write(d, "offset.gltf", s.as_bytes());
    expect_err(&p, &["offset.gltf", "exceeds buffer"]);
    // Reference to a missing accessor (validation).
    let s = tri_gltf(&[0, 1, 2], "", 4, None).replace(r#""POSITION":0"#, r#""POSITION":9"#);
    let p = write(d, "ref.gltf", s.as_bytes());
    expect_err(&p, &["ref.gltf", "invalid glTF"]);
    // Malformed JSON.
    let p = write(
        d,
        "bad.gltf",
        b"{\"asset\": {\"version\": \"2.0\"}, \"nodes\": [",
    );
    expect_err(&p, &["bad.gltf", "not a valid glTF"]);
    // URIs leaving the folder, absolute, or remote.
    for (name, uri) in [
        ("up.gltf", "../../etc/passwd"),
        ("abs.gltf", "/etc/passwd"),
        ("http.gltf", "http://example.com/a.bin"),
    ] {
        let s = format!(
            r#"{{"asset":{{"version":"2.0"}},"buffers":[{{"byteLength":4,"uri":"{uri}"}}]}}"#
        );
        let p = write(d, name, s.as_bytes());
        expect_err(&p, &[name, "refused"]);
    }
    // External buffer shorter than its byteLength.
    write(d, "short.bin", &[0u8; 8]);
    let s = r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":64,"uri":"short.bin"}]}"#;
    let p = write(d, "short.gltf", s.as_bytes());
    expect_err(&p, &["short.gltf", "truncated"]);
    // Missing external buffer.
    let s = r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":64,"uri":"gone.bin"}]}"#;
    let p = write(d, "gone.gltf", s.as_bytes());
    expect_err(&p, &["gone.gltf", "gone.bin"]);
    // Draco (required extension) is refused as unsupported.
    let s = tri_gltf(
        &[0, 1, 2],
        r#""extensionsUsed":["KHR_draco_mesh_compression"],"extensionsRequired":["KHR_draco_mesh_compression"],"#,
        4,
        None,
    );
    let p = write(d, "draco.gltf", s.as_bytes());
    let e = expect_err(&p, &["draco.gltf", "KHR_draco_mesh_compression"]);
    assert!(matches!(e, Error::Unsupported(_)));
    // Missing file.
    let e = expect_err(&d.join("nothing.glb"), &["nothing.glb"]);
    assert!(matches!(e, Error::Io { .. }));
}

#[test]
fn glb_chunk_lengths_beyond_the_file_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let json = br#"{"asset":{"version":"2.0"}}  "#; // 28 bytes, 4-aligned
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend((12 + 8 + json.len() as u32).to_le_bytes());
    glb.extend((json.len() as u32 + 1000).to_le_bytes()); // chunk length beyond the file
    glb.extend(b"JSON");
    glb.extend(json);
    let p = write(tmp.path(), "long.glb", &glb);
    expect_err(&p, &["long.glb"]);
    // A BIN chunk shorter than the buffer's byteLength.
    let json = br#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":400}]}  "#;
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend((12 + 8 + json.len() as u32 + 8 + 8).to_le_bytes());
    glb.extend((json.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(json);
    glb.extend(8u32.to_le_bytes());
    glb.extend(b"BIN\0");
    glb.extend([0u8; 8]);
    let p = write(tmp.path(), "shortbin.glb", &glb);
    expect_err(&p, &["shortbin.glb", "truncated"]);
}

#[test]
fn strips_and_fans_are_converted_and_points_skipped() {
    let tmp = tempfile::tempdir().unwrap();
    // Strip 0,1,2,0 → triangles (0,1,2) and (2,1,0): both kept (two-sided, distinct order).
    let p = write(
        tmp.path(),
        "strip.gltf",
        tri_gltf(&[0, 1, 2, 0], "", 5, None).as_bytes(),
    );
    let s = io::load_scene(&p, &LoadOptions::default()).unwrap();
    assert_eq!(&s.triangles()[..], &[[0, 1, 2], [2, 1, 0]]);
    let p = write(
        tmp.path(),
        "fan.gltf",
        tri_gltf(&[0, 1, 2], "", 6, None).as_bytes(),
    );
    let s = io::load_scene(&p, &LoadOptions::default()).unwrap();
    assert_eq!(&s.triangles()[..], &[[0, 1, 2]]);
    let p = write(
        tmp.path(),
        "points.gltf",
        tri_gltf(&[0, 1, 2], "", 0, None).as_bytes(),
    );
    let l = io::load(&p, &LoadOptions::default()).unwrap();
    assert_eq!(l.scene.triangle_count(), 0);
    assert!(
        l.info.warnings.iter().any(|w| w.contains("Points")),
        "{:?}",
        l.info.warnings
    );
}

#[test]
fn sparse_accessors_are_applied() {
    // Positions accessor without a buffer view (zeros) with a sparse override of vertices 1, 2.
    let mut b: Vec<u8> = Vec::new();
    for i in [1u16, 2] {
        b.extend(i.to_le_bytes());
    }
    for f in [1.0f32, 0.0, 0.0, 0.0, 1.0, 0.0] {
        b.extend(f.to_le_bytes());
    }
    let s = format!(
        r#"{{"asset":{{"version":"2.0"}},"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
        "buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":4}},{{"buffer":0,"byteOffset":4,"byteLength":24}}],
        "accessors":[{{"componentType":5126,"count":3,"type":"VEC3",
          "sparse":{{"count":2,"indices":{{"bufferView":0,"componentType":5123}},"values":{{"bufferView":1}}}}}}]}}"#,
        b.len(),
        b64_encode(&b)
    );
    let tmp = tempfile::tempdir().unwrap();
    let p = write(tmp.path(), "sparse.gltf", s.as_bytes());
    let scene = io::load_scene(&p, &LoadOptions::default()).unwrap();
    let f = scene.frame();
    assert_eq!(f.positions(), vec![Vec3A::ZERO, Vec3A::X, Vec3A::Y]);
}

#[test]
fn hostile_obj_inputs_give_typed_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let p = write(
        tmp.path(),
        "idx.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
    );
    expect_err(&p, &["idx.obj"]);
    let p = write(
        tmp.path(),
        "nan.obj",
        b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
    );
    expect_err(&p, &["nan.obj", "not finite"]);
    let p = write(
        tmp.path(),
        "quad.obj",
        b"mtllib ../../etc/passwd\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n",
    );
    let s = io::load_scene(&p, &LoadOptions::default()).unwrap();
    assert_eq!(s.triangle_count(), 2, "quads are triangulated");
    let e = expect_err(&tmp.path().join("none_####.obj"), &["none_####.obj"]);
    assert!(matches!(e, Error::InvalidFile { .. }));
}

/// Truncated and bit-flipped copies of small assets load or fail, never panic.
#[test]
fn mutation_smoke_test_never_panics() {
    let dir = assets();
    let files = [
        "khronos_AnimatedTriangle/AnimatedTriangle.gltf",
        "khronos_SimpleSkin/SimpleSkin.gltf",
        "khronos_AnimatedMorphCube/AnimatedMorphCube.glb",
        "khronos_BoxAnimated/BoxAnimated.glb",
        "khronos_RiggedSimple/RiggedSimple.gltf",
    ];
    // The loader turns a parser panic into an error as a last resort; count panics anyway.
    static PANICS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let prev = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if std::thread::current().name() == Some("mutation_smoke_test_never_panics") {
            PANICS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        }
        prev(info);
    }));
    let mut rng = dynray::procedural::Rng::new(0x5eed);
    let (mut ok, mut refused) = (0, 0);
    for f in files {
        let path = dir.join(f);
        let bytes = std::fs::read(&path).unwrap();
        let mut variants: Vec<Vec<u8>> = (1..24)
            .map(|k| bytes[..bytes.len() * k / 24].to_vec())
            .collect();
        for _ in 0..150 {
            let mut b = bytes.clone();
            for _ in 0..1 + (rng.next_u64() % 4) as usize {
                let i = (rng.next_u64() % b.len() as u64) as usize;
                b[i] ^= 1 << (rng.next_u64() % 8);
            }
            variants.push(b);
        }
        for v in variants {
            match io::gltf::load_bytes(&path, &v, &LoadOptions::default()) {
                Ok(l) => {
                    ok += 1;
                    let mut fr = l.scene.frame();
                    l.scene.evaluate(l.scene.time_range().1 * 0.5, &mut fr);
                }
                Err(_) => refused += 1,
            }
        }
    }
    let obj = b"o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -1 -2 -3\n";
    for k in 0..obj.len() {
        let _ = io::obj::parse(Path::new("m.obj"), &obj[..k]);
        for bit in 0..8 {
            let mut b = obj.to_vec();
            b[k] ^= 1 << bit;
            let _ = io::obj::parse(Path::new("m.obj"), &b);
        }
    }
    println!("mutations: {ok} loaded, {refused} refused");
    assert_eq!(
        PANICS.load(std::sync::atomic::Ordering::SeqCst),
        0,
        "a mutation panicked"
    );
    assert!(refused > 0 && ok > 0);
}

fn dynray(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_dynray"))
        .args(args)
        .output()
        .unwrap()
}

/// `dynray render` of a few frames of Fox, CesiumMan and the horse, reference and brute
/// accelerators, 1 and 2 threads: identical EXR files.
#[test]
fn cli_renders_real_scenes_identically_across_threads() {
    let dir = assets();
    let tmp = tempfile::tempdir().unwrap();
    let scenes = [
        dir.join("khronos_Fox/Fox.glb"),
        dir.join("khronos_CesiumMan/CesiumMan.glb"),
        dir.join("seq_horse_gallop/000#.obj"),
    ];
    for (si, scene) in scenes.iter().enumerate() {
        for accel in ["reference", "brute"] {
            let mut outs = Vec::new();
            for threads in ["1", "2"] {
                let out = tmp.path().join(format!("s{si}_{accel}_{threads}/f_##.exr"));
                let o = dynray(&[
                    "render",
                    scene.to_str().unwrap(),
                    "--frames",
                    "0..3",
                    "--size",
                    "40x32",
                    "--accel",
                    accel,
                    "--threads",
                    threads,
                    "--aov",
                    "color,z,tri",
                    "--out",
                    out.to_str().unwrap(),
                ]);
                assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
                outs.push(out);
            }
            for f in 0..3 {
                let a = std::fs::read(outs[0].with_file_name(format!("f_{f:02}.exr"))).unwrap();
                let b = std::fs::read(outs[1].with_file_name(format!("f_{f:02}.exr"))).unwrap();
                assert_eq!(a, b, "{} {accel} frame {f}", scene.display());
            }
        }
    }
    let o = dynray(&["info", dir.join("khronos_Fox/Fox.glb").to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    for needle in [
        "576",
        "joints      24",
        "Survey",
        "Walk",
        "Run",
        "skinned or morphed",
        "changing",
    ] {
        assert!(text.contains(needle), "info lacks `{needle}`:\n{text}");
    }
    let o = dynray(&["info", dir.join("seq_horse_gallop").to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("arbitrary per-vertex"));
}
