//! Subsystems: nested instances, parameter overrides evaluated in the including file,
//! interface ports mapped to inner ports, flattened names.

mod common;

#[test]
fn nested_subsystem_with_overrides_matches_the_closed_form() {
    let out = common::run_ok("tests/models/subsystems/plant.toml");
    let names: Vec<String> = out.memory.signals.iter().map(|s| s.name()).collect();
    assert!(names.contains(&"plant/fast/lag.out".to_string()), "{names:?}");
    assert!(names.contains(&"plant/slow/lag.out".to_string()), "{names:?}");
    // K = 3 (from the top file's k_total through `gain`), tau1 = 0.2 s (overridden with
    // units), tau2 = 1 s (default): step response of K / ((0.2 s + 1)(s + 1)).
    let (k, t1, t2) = (3.0, 0.2, 1.0);
    let exact = |t: f64| k * (1.0 - (t1 * (-t / t1).exp() - t2 * (-t / t2).exp()) / (t1 - t2));
    let y = out.series("probe.out");
    let fast = out.series("plant/fast/lag.out");
    for (i, &t) in out.memory.times.iter().enumerate() {
        assert!((y[i] - exact(t)).abs() < 1e-8, "t = {t}: {} vs {}", y[i], exact(t));
        assert!((fast[i] - k * (1.0 - (-t / t1).exp())).abs() < 1e-8);
    }
}

#[test]
fn subsystem_override_errors_point_at_the_instance() {
    let dir = common::Scratch::new("subsystems");
    std::fs::create_dir_all(dir.join("lib")).unwrap();
    let root = common::repo_root().join("tests/models/subsystems/lib");
    for f in ["first_order.toml", "two_lags.toml"] {
        std::fs::copy(root.join(f), dir.join("lib").join(f)).unwrap();
    }
    let text = "[simulation]\nstop_time = 1\n\n[blocks.p]\ntype = \"lib/two_lags.toml\"\ntau_fsat = \"1 s\"\n";
    std::fs::write(dir.join("m.toml"), text).unwrap();
    let lib = blocksim_blocks::library();
    let Err(e) = blocksim_engine::prepare(&dir.join("m.toml"), &[], &lib) else { panic!("accepted a typo") };
    assert!(e.message.contains("tau_fsat"), "{}", e.render());
    assert_eq!(e.help.as_deref(), Some("did you mean `tau_fast`?"));
    assert!(e.location.as_deref().unwrap().ends_with("m.toml:6:1"), "{:?}", e.location);

    let text = "[simulation]\nstop_time = 1\n\n[blocks.p]\ntype = \"lib/two_lags.toml\"\ntau_fast = \"1 m\"\n";
    std::fs::write(dir.join("m.toml"), text).unwrap();
    let Err(e) = blocksim_engine::prepare(&dir.join("m.toml"), &[], &lib) else {
        panic!("accepted a length for a time")
    };
    assert_eq!(e.kind, blocksim_engine::ModelErrorKind::Dimension, "{}", e.render());

    let text = "[simulation]\nstop_time = 1\n\n[blocks.p]\ntype = \"lib/two_lags.toml\"\n\n[blocks.c]\ntype = \"constant\"\nvalue = 1\n\n[connections]\ns = [\"c.out -> p.uu\"]\n";
    std::fs::write(dir.join("m.toml"), text).unwrap();
    let Err(e) = blocksim_engine::prepare(&dir.join("m.toml"), &[], &lib) else { panic!("accepted a bad port") };
    assert!(e.message.contains("no input `uu`"), "{}", e.render());
    assert_eq!(e.help.as_deref(), Some("did you mean `u`?"));
}
