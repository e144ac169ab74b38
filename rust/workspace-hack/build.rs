// Empty: a build script makes cargo resolve the [build-dependencies], whose
// features are the point of this crate.
fn main() {}
