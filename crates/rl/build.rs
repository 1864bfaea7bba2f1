fn main() {
    // The tests use rpsa-envs; in a workspace-wide build feature unification
    // links MuJoCo into them, so they need the rpath too.
    rpsa_build_support::emit_mujoco_rpath_if_present();
}
