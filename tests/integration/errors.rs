//! The library's errors as data: the variant of `rled::Error` and its fields (field,
//! value, reason; path and the operating system's error), not only the message.

use crate::common::{s, tmpdir};
use rled::{Error, Scenario};

#[test]
fn a_bad_setting_is_an_input_error_naming_field_value_and_reason() {
    let sc = Scenario::from_toml_resolved("[gains]\ngamma = -2.0\n").expect("parses");
    let e = sc.validate().expect_err("gamma < 0 is refused");
    let Error::Input(ref ev) = e else {
        panic!("expected Error::Input, got {e:?}")
    };
    assert_eq!(
        (ev.field.as_str(), ev.value.as_str(), ev.reason.as_str()),
        ("gains.gamma", "-2", "must be > 0")
    );
    assert_eq!(e.to_string(), "gains.gamma = -2: must be > 0");
    assert_eq!(e.evidence(), Some(ev));
}

#[test]
fn text_that_does_not_parse_is_a_parse_error() {
    let e = Scenario::from_toml_resolved("[gains\n").expect_err("not TOML");
    assert!(
        matches!(e, Error::Parse(ref r) if r.starts_with("line 1: ")),
        "{e:?}"
    );
    assert_eq!(e.evidence(), None);
}

#[test]
fn an_unusable_output_directory_is_a_file_error_with_its_path() {
    let d = tmpdir("errors-out");
    let blocker = d.join("a-file");
    std::fs::write(&blocker, "").unwrap();
    let out = blocker.join("witnesses");
    let e = rled::output::check_dir("--witness-dir", &out).expect_err("under a file");
    match &e {
        Error::File {
            path,
            reason,
            source,
            ..
        } => {
            assert_eq!(path, &out);
            assert_eq!(reason, &format!("{} is not a directory", s(&blocker)));
            assert!(source.is_none());
        }
        other => panic!("expected Error::File, got {other:?}"),
    }
    assert_eq!(
        e.to_string(),
        format!(
            "--witness-dir {}: {} is not a directory",
            s(&out),
            s(&blocker)
        )
    );
    assert!(rled::output::check_dir("--witness-dir", &d.join("new")).is_ok());
}

#[test]
fn scenario_files_that_cannot_be_read_or_parsed_are_file_errors() {
    let d = tmpdir("errors-files");
    let missing = d.join("missing.toml");
    let e = Scenario::from_file(&missing).expect_err("no such file");
    let Error::File { path, source, .. } = &e else {
        panic!("expected Error::File, got {e:?}")
    };
    assert_eq!(path, &missing);
    assert_eq!(
        source.as_ref().map(std::io::Error::kind),
        Some(std::io::ErrorKind::NotFound)
    );
    assert!(
        e.to_string()
            .starts_with(&format!("cannot read scenario file {}: ", s(&missing)))
    );

    let bad = d.join("bad.toml");
    std::fs::write(&bad, "[simulation]\nts = \"fast\"\n").unwrap();
    let e = Scenario::from_file(&bad).expect_err("ts is not a number");
    let Error::File {
        path,
        reason,
        source,
        ..
    } = &e
    else {
        panic!("expected Error::File, got {e:?}")
    };
    assert_eq!(path, &bad);
    assert!(reason.starts_with("line 2: `ts = \"fast\"`: "), "{reason}");
    assert!(source.is_none());
    assert_eq!(e.to_string(), format!("{}: {reason}", s(&bad)));
}

#[test]
fn a_context_keeps_the_inner_kind_and_evidence() {
    let d = tmpdir("errors-context");
    let cfg = d.join("arm.toml");
    std::fs::write(&cfg, "[arm]\nmodel = \"urdf\"\nurdf = \"no-such.urdf\"\n").unwrap();
    let e = Scenario::from_file(&cfg).expect_err("the URDF is missing");
    let Error::Context { context, inner } = &e else {
        panic!("expected Error::Context, got {e:?}")
    };
    assert_eq!(context, "arm.urdf");
    let urdf = d.canonicalize().unwrap().join("no-such.urdf");
    assert!(
        matches!(&**inner, Error::File { path, source: Some(_), .. } if path == &urdf),
        "{inner:?}"
    );
    assert!(matches!(e.innermost(), Error::File { .. }));
    assert!(
        e.to_string()
            .starts_with(&format!("arm.urdf: cannot read {}: ", s(&urdf)))
    );

    let e = rled::verification::MergePlan::new(Vec::new()).expect_err("no shards");
    assert!(
        matches!(&e, Error::Argument(ev) if ev.field.is_empty()),
        "{e:?}"
    );
    assert_eq!(e.to_string(), "no shard reports given");
}
