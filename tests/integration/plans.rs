//! The library's budget, the reproduction's verify budget and `verify`'s shard plans,
//! through their public functions. (The `rled` library has no unit tests, so that `cargo
//! test` does not compile it a second time with `cfg(test)`: it instantiates the whole
//! simulator for every arm, the longest compile of the workspace.)

mod budget {
    use rled::budget::*;

    #[test]
    fn run_over_the_limit_names_the_field_that_drives_it() {
        let mut b = Budget::new("simulate", false);
        let run = RunShape {
            horizon: (1e6, "simulation.horizon"),
            ts: (1e-3, "simulation.ts"),
            substeps: (10, "simulation.substeps"),
        };
        let e = b.runs(&run, 1.0, 2, false).unwrap_err().to_string();
        // 10⁹ periods × 10 substeps × 4 stages.
        assert!(
            e.starts_with("simulation.horizon = 1000000: one run needs 4.00e10 RK4 stages"),
            "{e}"
        );
        // The same run is accepted with --force-large.
        let mut f = Budget::new("simulate", true);
        f.runs(&run, 1.0, 2, false).unwrap();
    }

    #[test]
    fn periods_beyond_2_pow_53_are_refused_even_when_forced() {
        let mut b = Budget::new("simulate", true);
        let run = RunShape {
            horizon: (10.0, "simulation.horizon"),
            ts: (1e-300, "simulation.ts"),
            substeps: (10, "simulation.substeps"),
        };
        let e = b.runs(&run, 1.0, 2, false).unwrap_err().to_string();
        assert!(e.starts_with("simulation.ts = "), "{e}");
    }

    #[test]
    fn the_paper_run_fits() {
        let mut b = Budget::new("simulate", false);
        let run = RunShape {
            horizon: (10.0, "simulation.horizon"),
            ts: (1e-3, "simulation.ts"),
            substeps: (10, "simulation.substeps"),
        };
        b.runs(&run, 1.0, 2, false).unwrap();
        // 10 000 periods × 10 substeps × 4 stages.
        assert_eq!(b.stages(), 4e5);
        b.finish("simulation").unwrap();
    }
}

mod reproduction {
    use rled::reproduction::*;
    use rled::scenario::Scenario;
    use rled_reports::paper::Setting;
    use rled_verify::DisturbanceSpec;

    #[test]
    fn the_page_words_follow_the_scenario() {
        // The built-in scenario is the paper's §5: the page keeps the paper's words.
        let paper = setting(&Scenario::default());
        assert_eq!(paper, Setting::paper());
        assert_eq!(
            paper.steady_state_definition(),
            "e_ss(X) = max_i max_{t ≥ 5 s} |e_i(t)| of run X at the sample instants (paper's w, 10 s); a diverged run has e_ss = ∞"
        );
        assert_eq!(paper.a_true(), "a(250 g)");
        // Another horizon, payload and disturbance are named as they are.
        let mut s = Scenario::default();
        s.simulation.horizon = 6.0;
        s.arm.payload = 0.1;
        s.disturbance = DisturbanceSpec::Zero;
        let other = setting(&s);
        assert_eq!(other.a_true(), "a(100 g)");
        let d = other.steady_state_definition();
        assert!(
            d.contains("t ≥ 3 s") && d.contains("the scenario's w, 6 s"),
            "{d}"
        );
    }

    fn scenario(config: Option<&str>, quick: bool) -> Scenario {
        let path = config.map(|c| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(c));
        let mut s = path.map_or_else(Scenario::default, |p| Scenario::from_file(&p).unwrap());
        verify_budget(&mut s, quick);
        s
    }

    #[test]
    fn the_built_in_scenario_runs_its_verify_budget_unscaled() {
        for quick in [true, false] {
            let mut s = scenario(None, quick);
            let before = s.verify.clone();
            let t = verify_seconds(&s).unwrap();
            eprintln!("built-in, quick = {quick}: {t:.1} s");
            assert!(scale_verify(&mut s, quick).unwrap().is_none());
            assert_eq!(s.verify, before);
        }
    }

    #[test]
    fn a_chain_is_scaled_until_it_fits_and_says_what_changed() {
        for quick in [true, false] {
            let mut s = scenario(Some("examples/arm3.toml"), quick);
            let before = s.verify.clone();
            let t0 = verify_seconds(&s).unwrap();
            let sc = scale_verify(&mut s, quick).unwrap().expect("scaled");
            eprintln!("arm3, quick = {quick}: {t0:.1} s → {sc:?}");
            assert_eq!(sc.estimated_seconds_before, t0);
            assert!(sc.estimated_seconds < t0);
            assert!(s.verify.samples < before.samples);
            assert!(sc.changed.iter().any(|c| c.starts_with("verify.samples ")));
            // The scaled settings are valid settings.
            s.validate().unwrap();
        }
    }
}

mod verification {
    use rled::scenario::Scenario;
    use rled::verification::*;

    #[test]
    fn shards_parse_and_refuse_with_the_field() {
        assert_eq!(parse_shard("--shard", "2/4").unwrap(), (2, 4));
        assert_eq!(parse_shard("--shard", " 1 / 1 ").unwrap(), (1, 1));
        for bad in ["0/4", "5/4", "1/0", "a/4", "2", "2/b"] {
            let e = parse_shard("shard", bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("shard = {bad}")), "{e}");
        }
    }

    #[test]
    fn the_shards_cover_every_sample_once() {
        let mut s = Scenario::default();
        s.verify.samples = 11;
        s.verify.violation_rate = None;
        let mut all: Vec<u64> = Vec::new();
        for k in 1..=3 {
            let p = VerifyPlan::new(s.clone(), Some(&format!("{k}/3")), "--shard").unwrap();
            let part = p.indices();
            assert_eq!(part.len() as u64, p.samples());
            all.extend(part);
        }
        all.sort_unstable();
        assert_eq!(all, (0..11).collect::<Vec<_>>());
        assert!(VerifyPlan::new(s, None, "--shard").unwrap().finishes());
    }

    #[test]
    fn first_difference_names_the_path() {
        let a = serde_json::json!({"x": {"y": [1, 2]}, "z": 1});
        let b = serde_json::json!({"x": {"y": [1, 3]}, "z": 1});
        assert_eq!(
            first_difference("scenario", &a, &b),
            Some(("scenario.x.y[1]".into(), "2".into(), "3".into()))
        );
        assert_eq!(first_difference("scenario", &a, &a), None);
        let c = serde_json::json!({"x": {"y": [1, 2], "w": 4}, "z": 2});
        assert_eq!(
            differences("s", &a, &c),
            vec![
                ("s.x.w".to_string(), "<absent>".to_string(), "4".to_string()),
                ("s.z".into(), "1".into(), "2".into())
            ]
        );
    }
}
