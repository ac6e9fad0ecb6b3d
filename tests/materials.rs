//! Materials from the file: base colour factor × texture (through the texCoord set it names,
//! with the sampler's modes) × `COLOR_0`, emissive strength, decoded once per scene; the real
//! models' textures; and the documented fallbacks for images that cannot be used (missing,
//! undecodable, a 40000×40000 declaration), none of which panics or allocates the declared size.

mod common;

use dynray::io::gltf;
use dynray::io::LoadOptions;
use dynray::{AlphaMode, Filter, Wrap};
use dynray::{Aovs, Film};
use std::path::Path;

/// Base64 of `b` (standard alphabet, padded).
fn b64(b: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in b.chunks(3) {
        let n = u32::from(c[0]) << 16
            | u32::from(*c.get(1).unwrap_or(&0)) << 8
            | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

fn png(w: u32, h: u32, rgba: [u8; 4]) -> Vec<u8> {
    let mut out = Vec::new();
    image::RgbaImage::from_pixel(w, h, image::Rgba(rgba))
        .write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

/// A one-triangle glTF facing +z (positions, TEXCOORD_1, COLOR_0) whose material reads
/// `image_uri` through texCoord 1, written to `dir/scene.gltf`.
fn write_scene(dir: &Path, image_uri: &str, sampler: &str) -> std::path::PathBuf {
    let mut buf = Vec::new();
    for v in [[-1.0f32, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in v {
            buf.extend(c.to_le_bytes());
        }
    }
    for v in [[0.0f32, 1.0], [1.0, 1.0], [0.5, 0.0]] {
        for c in v {
            buf.extend(c.to_le_bytes());
        }
    }
    for _ in 0..3 {
        for c in [1.0f32, 0.5, 1.0] {
            buf.extend(c.to_le_bytes());
        }
    }
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
        "nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_1":1,"COLOR_0":2}},"material":0}}]}}],
        "materials":[{{"pbrMetallicRoughness":{{"baseColorFactor":[0.5,1,1,1],
            "baseColorTexture":{{"index":0,"texCoord":1}}}},
            "emissiveFactor":[0.1,0,0],
            "extensions":{{"KHR_materials_emissive_strength":{{"emissiveStrength":2}}}},
            "alphaMode":"MASK","alphaCutoff":0.25,"doubleSided":false}}],
        "extensionsUsed":["KHR_materials_emissive_strength"],
        "textures":[{{"source":0,"sampler":0}}],
        "samplers":[{sampler}],
        "images":[{{"uri":"{image_uri}"}}],
        "buffers":[{{"byteLength":{len},"uri":"data:application/octet-stream;base64,{data}"}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},
                       {{"buffer":0,"byteOffset":36,"byteLength":24}},
                       {{"buffer":0,"byteOffset":60,"byteLength":36}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}},
                     {{"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"}},
                     {{"bufferView":2,"componentType":5126,"count":3,"type":"VEC3"}}]}}"#,
        len = buf.len(),
        data = b64(&buf)
    );
    let p = dir.join("scene.gltf");
    std::fs::write(&p, json).unwrap();
    p
}

fn load(p: &Path) -> dynray::Result<dynray::io::Loaded> {
    gltf::load(p, &LoadOptions::default())
}

/// Renders the triangle head on and returns the film (albedo and uv channels on).
fn render(l: &dynray::io::Loaded) -> Film {
    let aovs = Aovs {
        albedo: true,
        uv: true,
        ..Aovs::default()
    };
    common::render_full_reference(&l.scene, 32, aovs)
}

/// The factor, the texture (sRGB 255/0/0 → linear 1/0/0), the vertex colour and the texCoord
/// set multiply into the albedo; the sampler's modes, the emissive strength, the alpha mode and
/// the side rule are read as the file says.
#[test]
fn factor_texture_and_vertex_colour_multiply() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("red.png"), png(4, 4, [255, 0, 0, 255])).unwrap();
    let p = write_scene(
        dir.path(),
        "red.png",
        r#"{"magFilter":9728,"wrapS":33071,"wrapT":33648}"#,
    );
    let l = load(&p).unwrap();
    let app = l.scene.appearance();
    assert!(l.info.warnings.is_empty(), "{:?}", l.info.warnings);
    assert_eq!(app.images.len(), 1);
    let t = app.textures[0];
    assert_eq!(
        (t.wrap_s, t.wrap_t, t.filter),
        (Wrap::Clamp, Wrap::Mirror, Filter::Nearest)
    );
    let m = &app.materials[0];
    assert_eq!(m.base_texture.map(|r| r.tex_coord), Some(1));
    assert_eq!(m.emissive, [0.2, 0.0, 0.0]);
    assert_eq!(m.alpha, AlphaMode::Mask(0.25));
    assert!(!m.double_sided);
    assert_eq!(app.uv.len(), 3);
    let film = render(&l);
    let alb = film.albedo.as_ref().unwrap();
    let uv = film.uv.as_ref().unwrap();
    let c = (16 * 32 + 16) as usize;
    assert_eq!(alb[c], [0.5, 0.0, 0.0], "factor × red texel × COLOR_0");
    // The centre pixel's uv is the interpolation of the vertices' TEXCOORD_1.
    assert!(
        uv[c][0] > 0.3 && uv[c][0] < 0.7 && uv[c][1] > 0.2 && uv[c][1] < 0.9,
        "{:?}",
        uv[c]
    );
    let hits = alb.iter().filter(|a| **a == [0.5, 0.0, 0.0]).count();
    assert!(hits > 100, "{hits} textured pixels");
}

/// Images that cannot be used are the documented fallback (a warning; the texture samples
/// white, so the albedo is the factor times the vertex colour), never a panic; a URI leaving
/// the folder and a texture index out of range are errors.
#[test]
fn unusable_images_fall_back_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("junk.png"), b"this is not a png").unwrap();
    // A PNG whose header declares 40000×40000 (CRC fixed so only the size is wrong).
    let mut huge = png(1, 1, [0, 0, 0, 255]);
    huge[16..20].copy_from_slice(&40000u32.to_be_bytes());
    huge[20..24].copy_from_slice(&40000u32.to_be_bytes());
    let crc = crc32(&huge[12..29]);
    huge[29..33].copy_from_slice(&crc.to_be_bytes());
    std::fs::write(dir.path().join("huge.png"), huge).unwrap();
    for (uri, says) in [
        ("missing.png", "missing.png"),
        ("junk.png", "not a PNG or JPEG"),
        ("huge.png", "40000x40000"),
    ] {
        let p = write_scene(dir.path(), uri, "{}");
        let l = load(&p).unwrap_or_else(|e| panic!("{uri}: {e}"));
        let w = l.info.warnings.join("\n");
        assert!(w.contains(says) && w.contains("white"), "{uri}: {w}");
        assert!(l.scene.appearance().images.is_empty());
        let film = render(&l);
        let c = (16 * 32 + 16) as usize;
        assert_eq!(film.albedo.as_ref().unwrap()[c], [0.5, 0.5, 1.0], "{uri}");
    }
    let p = write_scene(dir.path(), "../outside.png", "{}");
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("leaves the scene folder"), "{e}");
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace(r#""textures":[{"source":0"#, r#""textures":[{"source":7"#);
    std::fs::write(&p, text).unwrap();
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("textures[0].source"), "{e}");
}

/// CRC-32 as PNG chunks use it.
fn crc32(b: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &x in b {
        c ^= u32::from(x);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// The shared models' textures are decoded (PNG and JPEG) once each, and textured meshes have
/// coordinates for every vertex.
#[test]
fn real_models_have_their_textures() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets");
    for (rel, images) in [
        ("khronos_Fox/Fox.glb", 1),
        ("khronos_CesiumMan/CesiumMan.glb", 1),
        ("khronos_CesiumMilkTruck/CesiumMilkTruck.glb", 1),
    ] {
        let p = root.join(rel);
        if !p.exists() {
            eprintln!("skipped: {} missing", p.display());
            continue;
        }
        let l = load(&p).unwrap();
        let app = l.scene.appearance();
        assert_eq!(app.images.len(), images, "{rel}");
        assert!(
            app.images.iter().all(|i| i.width >= 64 && i.height >= 64),
            "{rel}"
        );
        assert_eq!(app.uv.len(), l.scene.animation().vertex_count(), "{rel}");
        assert!(l.info.warnings.is_empty(), "{rel}: {:?}", l.info.warnings);
    }
}
