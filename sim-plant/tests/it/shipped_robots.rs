//! The robots shipped in config/robots are the ones the golden vectors were computed from.

use std::path::PathBuf;

#[test]
fn shipped_robots_are_the_tested_ones() {
    let config = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/robots");
    for name in ["exo4.urdf", "planar2.urdf"] {
        let shipped = std::fs::read_to_string(config.join(name)).expect("shipped robot");
        let tested = std::fs::read_to_string(crate::common::data_path(name)).expect("test robot");
        assert_eq!(
            shipped, tested,
            "{name}: config/robots and sim-plant/tests/data differ"
        );
        let model = sim_plant::urdf::parse(&shipped, name).expect("loads");
        assert!(model.nv() >= 2);
    }
}
