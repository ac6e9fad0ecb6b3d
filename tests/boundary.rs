//! The input boundary: a `Frame` or `Scene` that breaks an invariant cannot be built (a typed
//! `Error`, no panic), the checked mutations keep the invariants, and every structure's entry
//! (`AccelKind::visit`, then `update`) answers a frame of another scene or of a non-finite time
//! with an error or with the reference's hits, never a panic.

mod common;

use common::check_image;
use dynray::procedural::Procedural;
use dynray::{
    Accel, AccelKind, AccelVisitor, Appearance, Error, Frame, Keyframes, MeshRange, MotionKind,
    Scene,
};
use glam::Vec3A;
use std::sync::Arc;

fn ranges(r: &[(u32, u32)]) -> Arc<[MeshRange]> {
    r.iter()
        .map(|&(first_tri, mesh)| MeshRange { first_tri, mesh })
        .collect()
}

fn invalid_scene<T: std::fmt::Debug>(r: dynray::Result<T>, what: &str) -> String {
    match r {
        Err(Error::InvalidScene(m)) => m,
        other => panic!("{what}: expected InvalidScene, got {other:?}"),
    }
}

#[test]
fn frame_new_checks_indices_and_mesh_ranges() {
    let p = vec![Vec3A::ZERO, Vec3A::X, Vec3A::Y];
    let tris: Arc<[[u32; 3]]> = vec![[0, 1, 2], [2, 1, 0]].into();
    let ok = Frame::new(0.5, p.clone(), tris.clone(), ranges(&[(0, 0), (1, 1)])).unwrap();
    assert_eq!((ok.len(), ok.time(), ok.mesh_of(1)), (2, 0.5, 1));
    // Empty meshes share a start, one may end at the last triangle.
    Frame::new(
        0.0,
        p.clone(),
        tris.clone(),
        ranges(&[(0, 0), (2, 1), (2, 2)]),
    )
    .unwrap();
    Frame::new(0.0, Vec::new(), Vec::new().into(), ranges(&[])).unwrap();

    let m = invalid_scene(
        Frame::new(0.0, p.clone(), vec![[0, 1, 3]].into(), ranges(&[(0, 0)])),
        "index 3 of 3 vertices",
    );
    assert!(m.contains("triangle 0"), "{m}");
    invalid_scene(
        Frame::from_triangles(p[..2].to_vec(), vec![[0, 1, 2]]),
        "from_triangles with index 2 of 2 vertices",
    );
    invalid_scene(
        Frame::new(0.0, p.clone(), tris.clone(), ranges(&[])),
        "triangles without a mesh",
    );
    invalid_scene(
        Frame::new(0.0, p.clone(), tris.clone(), ranges(&[(1, 0)])),
        "first mesh starts at 1",
    );
    invalid_scene(
        Frame::new(
            0.0,
            p.clone(),
            tris.clone(),
            ranges(&[(0, 0), (2, 1), (1, 2)]),
        ),
        "mesh starts out of order",
    );
    invalid_scene(
        Frame::new(0.0, p, tris, ranges(&[(0, 0), (3, 1)])),
        "mesh starts past the last triangle",
    );
}

#[test]
fn frame_mutations_keep_the_vertex_count() {
    let mut f =
        Frame::from_triangles(vec![Vec3A::ZERO, Vec3A::X, Vec3A::Y], vec![[0, 1, 2]]).unwrap();
    f.refill(2.0, [Vec3A::ONE, Vec3A::Z, Vec3A::X]).unwrap();
    assert_eq!((f.time(), f.positions()[0]), (2.0, Vec3A::ONE));
    for n in [2, 4] {
        let m = invalid_scene(
            f.refill(3.0, vec![Vec3A::ZERO; n]),
            "refill of another count",
        );
        assert!(m.contains(&format!("gave {n}")), "{m}");
        assert_eq!(f.positions().len(), 3);
        assert_eq!(f.time(), 2.0, "a failed refill keeps the time");
    }
    f.positions_mut()[1] = Vec3A::new(f32::NAN, 0.0, 0.0);
    f.set_time(4.0);
    assert_eq!(f.time(), 4.0);
    assert!(f.tri_bounds(0).is_none(), "a non-finite vertex: no box");

    // Evaluating another scene into a frame makes it that scene's frame.
    let a = Procedural::Wave.build(200, 1).unwrap();
    let b = Procedural::Marbles.build(500, 1).unwrap();
    let mut fa = a.frame();
    b.evaluate(0.1, &mut fa);
    let fb = {
        let mut f = b.frame();
        b.evaluate(0.1, &mut f);
        f
    };
    assert_eq!(fa.triangles(), fb.triangles());
    assert_eq!(fa.positions(), fb.positions());
    assert_eq!(fa.mesh_ranges(), fb.mesh_ranges());
}

#[test]
fn scene_setters_are_checked() {
    let p = vec![Vec3A::ZERO, Vec3A::X, Vec3A::Y];
    let mut s = Scene::from_triangles(p.clone(), vec![[0, 1, 2]]).unwrap();
    invalid_scene(
        Scene::from_triangles(vec![Vec3A::ZERO, Vec3A::X, Vec3A::NAN], vec![[0, 1, 2]]),
        "a NaN position",
    );
    invalid_scene(
        Scene::from_triangles(p.clone(), vec![[0, 1, 3]]),
        "index past the vertices",
    );
    let bad = [
        Appearance {
            mesh_material: vec![Some(0)],
            ..Appearance::default()
        },
        Appearance {
            mesh_material: vec![None, None],
            ..Appearance::default()
        },
        Appearance {
            uv: vec![[0.0; 2]; 2],
            ..Appearance::default()
        },
        Appearance {
            color: vec![[1.0; 4]; 4],
            ..Appearance::default()
        },
    ];
    for (i, app) in bad.into_iter().enumerate() {
        invalid_scene(s.set_appearance(app), &format!("appearance {i}"));
    }
    s.set_appearance(Appearance {
        uv: vec![[0.0; 2]; 3],
        mesh_material: vec![None],
        ..Appearance::default()
    })
    .unwrap();
    assert_eq!(s.appearance().uv.len(), 3);

    let keys = |n: usize| {
        let k = vec![vec![Vec3A::ZERO; n]; 2];
        Arc::new(Keyframes::new(vec![0.0, 1.0], k, MotionKind::Deforming).unwrap())
    };
    invalid_scene(s.with_animation("four", keys(4)), "another vertex count");
    let moved = s.with_animation("three", keys(3)).unwrap();
    assert_eq!((moved.name(), moved.triangle_count()), ("three", 1));
}

/// Updates the visited structure with `frame` and, when that succeeds, traces a small image of
/// it through the tile renderer against the reference (exact structures only: the others have
/// their own kernels).
struct UpdateWith<'a> {
    frame: &'a Frame,
    scene: &'a Scene,
    exact: bool,
}

impl AccelVisitor for UpdateWith<'_> {
    type Output = dynray::Result<()>;
    fn visit<A: Accel + 'static>(self, mut accel: A) -> dynray::Result<()> {
        accel.update(self.frame)?;
        if self.exact && self.frame.time().is_finite() {
            let cam = self.scene.camera().at(self.frame.time());
            check_image(&accel, self.frame, &cam, 24, 16);
        }
        Ok(())
    }
}

/// Every kind, built for one scene, given a frame of another scene (another triangle count):
/// the per-frame structures rebuild and agree with the reference, the ones built from the
/// animation refuse it with an error. A frame at a non-finite time of the right scene is
/// either refused or traced; nothing panics.
#[test]
fn every_structure_answers_a_foreign_frame_with_an_error_or_the_truth() {
    let a = Procedural::Wave.build(300, 1).unwrap();
    let b = Procedural::Twister.build(700, 2).unwrap();
    let mut fb = b.frame();
    b.evaluate(b.frame_time(3), &mut fb);
    assert_ne!(a.triangle_count(), fb.len());
    let mut nan = a.frame();
    nan.set_time(f32::NAN);
    let (mut refused, mut rebuilt) = (Vec::new(), Vec::new());
    for &k in AccelKind::ALL {
        let v = UpdateWith {
            frame: &fb,
            scene: &b,
            exact: k.is_exact(),
        };
        match k.visit(&a, v).and_then(|r| r) {
            Ok(()) => rebuilt.push(k.name()),
            Err(e) => {
                assert!(
                    k.preprocesses(),
                    "{}: a per-frame structure refused: {e}",
                    k.name()
                );
                refused.push(k.name());
            }
        }
        let v = UpdateWith {
            frame: &nan,
            scene: &a,
            exact: false,
        };
        let _ = k.visit(&a, v);
    }
    for name in ["spacetime", "two-level", "auto"] {
        assert!(refused.contains(&name), "{name} took a foreign frame");
    }
    assert!(rebuilt.contains(&"grid-cgt") && rebuilt.contains(&"kdtree-frustum"));
}
