fn main() {
    rpsa_build_support::emit_mujoco_rpath();
}
