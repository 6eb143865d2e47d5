//! End-to-end and golden regression tests of procgen3d live in `tests/`.
