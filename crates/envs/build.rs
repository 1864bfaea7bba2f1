fn main() {
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_some() {
        rpsa_build_support::emit_mujoco_rpath();
    }
}
