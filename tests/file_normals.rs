//! Shading normals from the file: glTF `NORMAL` read and shown by the `shading_normal` AOV,
//! skinned with a 90° joint rotation, morphed with the targets' normal deltas, the fallback to
//! computed normals for unusable accessors (said in a warning); OBJ `vn`, split vertices at uv
//! seams, and `map_Kd` textures sampled through `vt`.

mod common;
#[path = "loaders_common/mod.rs"]
mod loaders_common;

use dynray::io::{load, LoadOptions, Loaded};
use dynray::{Aovs, Camera, CameraTrack, Film};
use glam::Vec3A;
use loaders_common::b64_encode;
use std::path::Path;

/// Accessor data of a test glTF: (type, values); a type ending in `_U16` is written as
/// unsigned shorts (joint indices), others as floats.
struct Acc(&'static str, Vec<f32>);

/// A glTF of one triangle facing +z, its accessors after POSITION (index 0) given by `accs`
/// (accessor `i + 1`), with `prim` (the primitive's extra JSON), `nodes` and `extra` (more
/// top-level JSON) spliced in; written to `dir/name`.
fn gltf(
    dir: &Path,
    name: &str,
    accs: &[Acc],
    prim: &str,
    nodes: &str,
    extra: &str,
) -> dynray::Result<Loaded> {
    let pos = Acc("VEC3", vec![-1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 0.0, 1.0, 0.0]);
    let mut buf = Vec::new();
    let (mut views, mut accessors) = (Vec::new(), Vec::new());
    for (i, a) in std::iter::once(&pos).chain(accs).enumerate() {
        let off = buf.len();
        let (ty, u16s) = match a.0.strip_suffix("_U16") {
            Some(t) => (t, true),
            None => (a.0, false),
        };
        for &f in &a.1 {
            if u16s {
                buf.extend((f as u16).to_le_bytes());
            } else {
                buf.extend(f.to_le_bytes());
            }
        }
        while !buf.len().is_multiple_of(4) {
            buf.push(0);
        }
        let width = match ty {
            "SCALAR" => 1,
            "VEC3" => 3,
            "VEC4" => 4,
            _ => 16,
        };
        let bytes = a.1.len() * if u16s { 2 } else { 4 };
        views.push(format!(
            r#"{{"buffer":0,"byteOffset":{off},"byteLength":{bytes}}}"#
        ));
        accessors.push(format!(
            r#"{{"bufferView":{i},"componentType":{},"count":{},"type":"{ty}"}}"#,
            if u16s { 5123 } else { 5126 },
            a.1.len() / width,
        ));
    }
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
        "nodes":[{nodes}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0{prim}}}}}]}}],
        "buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}],
        "bufferViews":[{}],"accessors":[{}]{extra}}}"#,
        buf.len(),
        b64_encode(&buf),
        views.join(","),
        accessors.join(",")
    );
    let p = dir.join(name);
    std::fs::write(&p, json).unwrap();
    load(&p, &LoadOptions::default())
}

/// The scene's shading normals at time 0, one per vertex, as the renderer reads them.
fn normals_at(l: &Loaded) -> Vec<Vec3A> {
    let a = l.scene.animation();
    let mut n = vec![Vec3A::splat(9.0); a.vertex_count()];
    assert!(a.normal_meshes().is_some_and(|f| f[0]), "file normals");
    a.evaluate_normals(0.0, &mut n);
    n
}

/// Renders the scene's frame at time 0 in the full mode, 32×32, with the shading normal, uv
/// and albedo channels.
fn render(l: &Loaded) -> Film {
    let aovs = Aovs {
        shading_normal: true,
        albedo: true,
        uv: true,
        ..Aovs::default()
    };
    common::render_full_reference(&l.scene, 32, aovs)
}

fn close(a: Vec3A, b: Vec3A) -> bool {
    (a - b).length() < 1e-5
}

/// The `shading_normal` AOV shows the file's normals (tilted away from the geometric +z, so
/// computed normals would differ): at the pixel over vertex 2 and everywhere the three
/// vertices agree; `dynray info`'s source (the animation's flags) names the mesh.
#[test]
fn gltf_normals_are_the_shading_normals() {
    let dir = tempfile::tempdir().unwrap();
    let n = Vec3A::new(0.6, 0.0, 0.8);
    let l = gltf(
        dir.path(),
        "n.gltf",
        &[Acc("VEC3", [0.6, 0.0, 0.8].repeat(3))],
        r#","NORMAL":1"#,
        r#"{"mesh":0}"#,
        "",
    )
    .unwrap();
    assert!(l.info.warnings.is_empty(), "{:?}", l.info.warnings);
    assert!(normals_at(&l).iter().all(|&m| close(m, n)));
    let film = render(&l);
    let ns = film.shading_normal.as_ref().unwrap();
    let hit: Vec<_> = ns.iter().filter(|v| **v != [0.0; 3]).collect();
    assert!(hit.len() > 50, "{} hit pixels", hit.len());
    for v in hit {
        assert!(close(Vec3A::from(*v), n), "{v:?}");
    }
}

/// A skinned triangle whose joint is turned 90° about z: the file's normal +x turns to +y
/// (the normal matrix of the joint's blend), and the geometry turns with it.
#[test]
fn skinned_normals_follow_a_90_degree_joint_rotation() {
    let dir = tempfile::tempdir().unwrap();
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let l = gltf(
        dir.path(),
        "skin.gltf",
        &[
            Acc("VEC3", [1.0, 0.0, 0.0].repeat(3)),
            Acc("VEC4_U16", [0.0, 0.0, 0.0, 0.0].repeat(3)),
            Acc("VEC4", [1.0, 0.0, 0.0, 0.0].repeat(3)),
        ],
        r#","NORMAL":1,"JOINTS_0":2,"WEIGHTS_0":3"#,
        &format!(r#"{{"mesh":0,"skin":0,"children":[1]}},{{"rotation":[0,0,{s},{s}]}}"#),
        r#","skins":[{"joints":[1]}]"#,
    )
    .unwrap();
    assert!(l.info.warnings.is_empty(), "{:?}", l.info.warnings);
    for m in normals_at(&l) {
        assert!(close(m, Vec3A::Y), "{m:?}");
    }
    let f = l.scene.frame();
    assert!(
        close(f.positions()[1], Vec3A::new(1.0, 1.0, 0.0)),
        "{:?}",
        f.positions()[1]
    );
}

/// A morph target's NORMAL delta, at the mesh's default weight ½: `normalize(n₀ + ½·δ)`.
#[test]
fn morph_normal_deltas_are_applied() {
    let dir = tempfile::tempdir().unwrap();
    let l = gltf(
        dir.path(),
        "morph.gltf",
        &[
            Acc("VEC3", [0.0, 0.0, 1.0].repeat(3)),
            Acc("VEC3", vec![0.0; 9]),
            Acc("VEC3", [2.0, 0.0, -1.0].repeat(3)),
        ],
        r#","NORMAL":1},"targets":[{"POSITION":2,"NORMAL":3}],"extras":{"#,
        r#"{"mesh":0,"weights":[0.5]}"#,
        "",
    )
    .unwrap();
    let want = Vec3A::new(1.0, 0.0, 0.5).normalize();
    for m in normals_at(&l) {
        assert!(close(m, want), "{m:?}");
    }
}

/// A NORMAL accessor of the wrong count is the documented fallback: a warning, and the mesh's
/// normals are computed (the geometric +z here); a non-finite normal is an error, like any
/// accessor's non-finite value.
#[test]
fn unusable_normals_fall_back_to_computed_ones() {
    let dir = tempfile::tempdir().unwrap();
    let l = gltf(
        dir.path(),
        "short.gltf",
        &[Acc("VEC3", vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0])],
        r#","NORMAL":1"#,
        r#"{"mesh":0}"#,
        "",
    )
    .unwrap();
    assert!(
        l.info
            .warnings
            .iter()
            .any(|w| w.contains("computed from the triangles")),
        "{:?}",
        l.info.warnings
    );
    assert!(l.scene.animation().normal_meshes().is_none());
    let film = render(&l);
    let ns = film.shading_normal.as_ref().unwrap();
    assert_eq!(ns[16 * 32 + 16], [0.0, 0.0, 1.0]);
    let e = gltf(
        dir.path(),
        "nan.gltf",
        &[Acc(
            "VEC3",
            vec![0.0, 0.0, 1.0, f32::NAN, 0.0, 1.0, 0.0, 0.0, 1.0],
        )],
        r#","NORMAL":1"#,
        r#"{"mesh":0}"#,
        "",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("NORMAL") && e.contains("not finite"), "{e}");
}

/// A unit square at z = 0 in two triangles, seen from +z.
const SQUARE: &str = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n";

/// OBJ `vn` are the shading normals (tilted from the geometric +z), normalised.
#[test]
fn obj_vn_are_the_shading_normals() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("n.obj");
    let text = format!("{SQUARE}vn 3 0 4\nf 1//1 2//1 3//1\nf 1//1 3//1 4//1\n");
    std::fs::write(&p, text).unwrap();
    let l = load(&p, &LoadOptions::default()).unwrap();
    assert_eq!(
        l.scene.animation().vertex_count(),
        4,
        "no split: corners agree"
    );
    let film = render(&l);
    let ns = film.shading_normal.as_ref().unwrap();
    let c = ns[16 * 32 + 16];
    assert!(close(Vec3A::from(c), Vec3A::new(0.6, 0.0, 0.8)), "{c:?}");
}

/// An 8×8 PNG of four 4×4 quadrants: red, green / blue, white (row 0 at the top).
fn png() -> Vec<u8> {
    let img = image::RgbaImage::from_fn(8, 8, |x, y| {
        image::Rgba(match (x < 4, y < 4) {
            (true, true) => [255, 0, 0, 255],
            (false, true) => [0, 255, 0, 255],
            (true, false) => [0, 0, 255, 255],
            (false, false) => [255, 255, 255, 255],
        })
    });
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

/// The square with `vt` (OBJ's v points up: image row 0 is the top), a `Kd 0.5 0.5 0.5`
/// material with `map_Kd MAP`, in `dir/scene/`, seen head on from +z; the image is written to
/// `scene/tex.png` and `outside.png` beside the folder.
fn textured(dir: &Path, map: &str) -> Loaded {
    let scene = dir.join("scene");
    std::fs::create_dir_all(&scene).unwrap();
    std::fs::write(scene.join("tex.png"), png()).unwrap();
    std::fs::write(dir.join("outside.png"), png()).unwrap();
    std::fs::write(
        scene.join("m.mtl"),
        format!("newmtl t\nKd 0.5 0.5 0.5\nmap_Kd {map}\n"),
    )
    .unwrap();
    let text = format!(
        "mtllib m.mtl\n{SQUARE}vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl t\n\
         f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n"
    );
    std::fs::write(scene.join("a.obj"), text).unwrap();
    let mut l = load(&scene.join("a.obj"), &LoadOptions::default()).unwrap();
    let cam = Camera::parse("eye=0,0,4,target=0,0,0").unwrap();
    l.scene.set_camera(CameraTrack::Fixed(cam));
    l
}

/// The first hit pixel whose texture coordinate lies in `lo..hi` on both axes.
fn pixel_with_uv(film: &Film, lo: f32, hi: f32) -> usize {
    let uv = film.uv.as_ref().unwrap();
    let alb = film.albedo.as_ref().unwrap();
    (0..uv.len())
        .find(|&i| alb[i] != [0.0; 3] && uv[i].iter().all(|c| (lo..hi).contains(c)))
        .expect("a pixel with that uv")
}

/// `map_Kd` is sampled through `vt` times `Kd`, with `v` flipped (the image's top-left
/// quadrant, red, shows at the square's top left); an image outside the folder is refused and
/// a missing one warned about, and both fall back to `Kd`.
#[test]
fn obj_map_kd_is_sampled_through_vt_and_confined() {
    let dir = tempfile::tempdir().unwrap();
    let l = textured(dir.path(), "tex.png");
    assert!(l.info.warnings.is_empty(), "{:?}", l.info.warnings);
    assert_eq!(l.scene.appearance().images.len(), 1);
    let film = render(&l);
    let alb = film.albedo.as_ref().unwrap();
    let w = film.width as usize;
    let tl = pixel_with_uv(&film, 0.1, 0.4);
    assert_eq!(alb[tl], [0.5, 0.0, 0.0], "red texel × Kd");
    assert!(
        tl % w < w / 2 && tl / w < w / 2,
        "red at the top left: pixel {tl}"
    );
    let br = pixel_with_uv(&film, 0.6, 0.9);
    assert_eq!(alb[br], [0.5, 0.5, 0.5], "white texel × Kd");
    assert!(
        br % w >= w / 2 && br / w >= w / 2,
        "white at the bottom right: pixel {br}"
    );
    for (map, why) in [
        ("../outside.png", "only files inside"),
        ("missing.png", "not read"),
    ] {
        let l = textured(dir.path(), map);
        assert!(
            l.info
                .warnings
                .iter()
                .any(|w| w.contains(why) && w.contains("Kd")),
            "{map}: {:?}",
            l.info.warnings
        );
        assert!(l.scene.appearance().images.is_empty(), "{map}");
        let film = render(&l);
        let alb = film.albedo.as_ref().unwrap();
        assert_eq!(alb[16 * 32 + 16], [0.5; 3], "{map}: Kd");
    }
}

/// A uv seam (position 1 drawn with two texture coordinates) splits that vertex only; the copy
/// keeps the original's position and its computed normal, so the shading stays smooth.
#[test]
fn obj_uv_seams_split_vertices_and_keep_smooth_normals() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("seam.obj");
    // Two triangles sharing the edge 2–3; position 2 has uv 2 in one and uv 4 in the other.
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\nvt 0 0\nvt 1 0\nvt 0 1\nvt 0.5 0.5\n\
        f 1/1 2/2 3/3\nf 2/4 4/2 3/3\n";
    std::fs::write(&p, text).unwrap();
    let l = load(&p, &LoadOptions::default()).unwrap();
    let s = &l.scene;
    assert_eq!(s.animation().vertex_count(), 5, "one copy of vertex 2");
    assert_eq!(s.triangles()[1][0], 4);
    let f = s.frame();
    assert_eq!(f.positions()[4], f.positions()[1]);
    let weld = s.animation().normal_weld().expect("a weld");
    assert_eq!(weld, &[0, 1, 2, 3, 1]);
}
