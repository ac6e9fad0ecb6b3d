//! All `std::arch` code of the crate lives in this module; other modules see safe lane types.
//!
//! (The lane types, packet slab and triangle tests and frustum classification are filled in by
//! the SIMD-core work; this file holds the packet vocabulary they share.)

mod ray4;

pub use ray4::Ray4;
