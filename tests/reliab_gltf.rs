//! glTF as the specification allows it and file access confined to the scene's folder
//! (issue 16): accessors without bufferView and sparse accessors, tolerant JSON, named GLB
//! header errors, version checks, images checked before the `gltf` crate sees them, and
//! external buffers read as regular files inside the folder, exactly `byteLength` bytes.

use dynray::io::{self, LoadOptions};
use std::path::{Path, PathBuf};

fn b64(data: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in data.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(T[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

const POS: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

fn pos_bytes() -> Vec<u8> {
    POS.iter().flat_map(|f| f.to_le_bytes()).collect()
}

/// One triangle; `buffer` is the buffer object's JSON, `accessor` the position accessor's.
fn doc(buffer: &str, accessor: &str, extra: &str) -> String {
    format!(
        r#"{{"asset":{{"version":"2.0"}},{extra}"scenes":[{{"nodes":[0]}}],"scene":0,
        "nodes":[{{"mesh":0}}],"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
        "buffers":[{buffer}],
        "bufferViews":[{{"buffer":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":8}}],
        "accessors":[{accessor}]}}"#
    )
}

fn embedded(data: &[u8]) -> String {
    format!(
        r#"{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}"#,
        data.len(),
        b64(data)
    )
}

const ACC: &str = r#"{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn positions(p: &Path) -> Vec<f32> {
    let scene = io::load_scene(p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let f = scene.frame();
    f.positions().iter().flat_map(|v| v.to_array()).collect()
}

fn refused(p: &Path, needle: &str) -> String {
    let e = io::load(p, &LoadOptions::default())
        .err()
        .unwrap_or_else(|| panic!("{} must be refused", p.display()))
        .to_string();
    assert!(e.contains(needle), "`{needle}` not in `{e}`");
    e
}

#[test]
fn accessors_without_buffer_view_are_zeros_and_sparse_accessors_fill_them() {
    let d = tempfile::tempdir().unwrap();
    let mut data = pos_bytes();
    data.extend([1u8, 0, 2, 0, 0, 0, 0, 0]); // sparse indices 1, 2 (u16), padded
    let zeros = doc(
        &embedded(&data),
        r#"{"componentType":5126,"count":3,"type":"VEC3"}"#,
        "",
    );
    let p = write(d.path(), "zeros.gltf", &zeros);
    assert!(positions(&p).iter().all(|&v| v == 0.0));
    // Sparse: vertices 1 and 2 take the first two values of view 0.
    let sparse = doc(
        &embedded(&data),
        r#"{"componentType":5126,"count":3,"type":"VEC3","sparse":{"count":2,
            "indices":{"bufferView":1,"componentType":5123},"values":{"bufferView":0}}}"#,
        "",
    );
    let p = write(d.path(), "sparse.gltf", &sparse);
    assert_eq!(positions(&p), [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
    // Sparse over a bufferView: vertex 2 replaced by (0,0,0).
    let over = doc(
        &embedded(&data),
        r#"{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","sparse":{"count":1,
            "indices":{"bufferView":1,"byteOffset":2,"componentType":5123},
            "values":{"bufferView":0}}}"#,
        "",
    );
    let p = write(d.path(), "over.gltf", &over);
    assert_eq!(positions(&p), [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
}

#[test]
fn valid_files_that_strict_parsing_refused_load() {
    let d = tempfile::tempdir().unwrap();
    let buf = embedded(&pos_bytes());
    let cases = [
        (
            "int_as_float",
            doc(&buf, &ACC.replace(r#""count":3"#, r#""count":3.0"#), ""),
        ),
        (
            "extras",
            doc(&buf, ACC, r#""extras":5,"#).replace(r#"{"mesh":0}"#, r#"{"mesh":0,"extras":"x"}"#),
        ),
        (
            "named",
            doc(
                &buf,
                ACC,
                r#""samplers":[{"name":"s"}],"materials":[{"name":"m"}],"textures":[{"name":"t"}],"#,
            ),
        ),
    ];
    for (name, text) in cases {
        let p = write(d.path(), &format!("{name}.gltf"), &text);
        assert_eq!(positions(&p), POS, "{name}");
    }
}

#[test]
fn wrong_versions_images_and_buffers_are_refused_by_name() {
    let d = tempfile::tempdir().unwrap();
    let buf = embedded(&pos_bytes());
    let p = write(
        d.path(),
        "v1.gltf",
        &doc(&buf, ACC, "").replace(r#""version":"2.0""#, r#""version":"1.0""#),
    );
    refused(&p, "glTF version 1.0 is not supported");
    let p = write(
        d.path(),
        "img.gltf",
        r#"{"asset":{"version":"2.0"},"images":[{}]}"#,
    );
    let e = refused(&p, "images[0] has neither a uri nor a bufferView");
    assert!(!e.contains("panic"), "{e}");
    let p = write(
        d.path(),
        "nouri.gltf",
        &doc(r#"{"byteLength":36}"#, ACC, ""),
    );
    let e = refused(&p, "buffer 0 has no uri");
    assert!(!e.contains("refers to the GLB BIN chunk"), "{e}");
}

fn glb(version: u32, declared_extra: u32, json: &str) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut out = b"glTF".to_vec();
    out.extend(version.to_le_bytes());
    out.extend((12 + 8 + j.len() as u32).to_le_bytes());
    out.extend((j.len() as u32 + declared_extra).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    out
}

#[test]
fn glb_header_errors_say_what_is_wrong() {
    let d = tempfile::tempdir().unwrap();
    let w = |name: &str, bytes: &[u8]| {
        let p = d.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let json = r#"{"asset":{"version":"2.0"}}"#;
    refused(
        &w("magic.glb", b"glTX\x02\0\0\0\x0c\0\0\0"),
        "GLB magic is not 'glTF'",
    );
    refused(
        &w("v1.glb", &glb(1, 0, json)),
        "GLB version 1 is not supported",
    );
    refused(
        &w("chunk.glb", &glb(2, 100, json)),
        "chunk 0 runs past the end of the file",
    );
    assert!(io::load(&w("good.glb", &glb(2, 0, json)), &LoadOptions::default()).is_ok());
}

#[cfg(unix)]
#[test]
fn external_buffers_stay_in_the_folder_and_are_read_as_regular_files_only() {
    let d = tempfile::tempdir().unwrap();
    let ext = |uri: &str, len: usize| format!(r#"{{"byteLength":{len},"uri":"{uri}"}}"#);
    // A relative symlink out of the folder: refused, and no byte of its target is shown.
    let secret = tempfile::tempdir().unwrap();
    std::fs::write(
        secret.path().join("secret"),
        b"TOPSECRETDATA-TOPSECRETDATA-TOPSECRETDATA-",
    )
    .unwrap();
    std::os::unix::fs::symlink(secret.path().join("secret"), d.path().join("x.bin")).unwrap();
    let p = write(d.path(), "sym.gltf", &doc(&ext("x.bin", 36), ACC, ""));
    let e = refused(&p, "outside the scene folder");
    assert!(!e.contains("TOPS") && !e.contains("5450"), "{e}");
    // /dev/zero and a FIFO: not regular files (refused at once, nothing read).
    std::os::unix::fs::symlink("/dev/zero", d.path().join("zero.bin")).unwrap();
    let p = write(d.path(), "zero.gltf", &doc(&ext("zero.bin", 36), ACC, ""));
    io::load(&p, &LoadOptions::default()).expect_err("/dev/zero must be refused");
    let fifo = d.path().join("fifo.bin");
    if std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        let p = write(d.path(), "fifo.gltf", &doc(&ext("fifo.bin", 36), ACC, ""));
        refused(&p, "not a regular file");
    }
    // A symlink inside the folder is followed; a 2 GB sparse file yields byteLength bytes.
    let big = d.path().join("big.bin");
    let f = std::fs::File::create(&big).unwrap();
    use std::io::Write;
    (&f).write_all(&pos_bytes()).unwrap();
    f.set_len(2 << 30).unwrap();
    std::os::unix::fs::symlink("big.bin", d.path().join("link.bin")).unwrap();
    let p = write(d.path(), "big.gltf", &doc(&ext("link.bin", 36), ACC, ""));
    assert_eq!(positions(&p), POS);
    // A 2 GB sparse .glb with a bad first byte is refused from its header.
    let g = d.path().join("huge.glb");
    let f = std::fs::File::create(&g).unwrap();
    (&f).write_all(b"XXXX").unwrap();
    f.set_len(2 << 30).unwrap();
    refused(&g, "GLB magic is not 'glTF'");
}
