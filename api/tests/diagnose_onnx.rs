//! `twinvault diagnose --segmenter onnx|classical` and `--retriever` through the
//! real binary on a tiny synthetic epoch: the chosen backend segments and the
//! chosen retriever cites, the version's job records both, and a missing
//! runtime, model or LanceDB table is a one-line error naming what is missing.
//!
//! The ONNX run needs ONNX Runtime (`bash tools/setup.sh` installs it, or set
//! `ORT_DYLIB_PATH`); without it that test fails with that instruction, as
//! `diagnose/tests/crack_onnx.rs` does.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use twinvault_store::{RefKind, Store};

const DATE: &str = "2027-01-01";

fn twinvault(store: &Path, args: &[&str], env: &[(&str, &Path)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_twinvault"))
        .arg("--store")
        .arg(store)
        .arg("--json")
        .args(args)
        .envs(env.iter().copied())
        .output()
        .unwrap()
}

fn ok(out: Output, what: &str) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null)
}

fn one_line_error(out: &Output) -> String {
    assert!(!out.status.success(), "succeeded");
    let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
    assert_eq!(err.lines().count(), 1, "not one line: {err}");
    err
}

/// A store holding asset `b` with one synthetic epoch of three small frames;
/// returns the store folder and the epoch's synth folder (its ground truth).
fn ingested(tmp: &Path) -> (PathBuf, PathBuf) {
    let (store, synth) = (tmp.join("store"), tmp.join("synth"));
    let s = synth.to_str().unwrap();
    let synth_args = [
        "synth",
        "--views",
        "2",
        "--closeups",
        "1",
        "--epochs",
        "0",
        "--width",
        "160",
        "--height",
        "120",
        "--out",
        s,
    ];
    ok(twinvault(&store, &synth_args, &[]), "synth");
    ok(twinvault(&store, &["init"], &[]), "init");
    ok(
        twinvault(&store, &["asset", "create", "b", "--kind", "bridge"], &[]),
        "asset create",
    );
    let epoch = synth.join("epoch_00");
    let ingest = [
        "ingest",
        "epoch",
        "--asset",
        "b",
        "--date",
        DATE,
        epoch.to_str().unwrap(),
    ];
    ok(twinvault(&store, &ingest, &[]), "ingest");
    (store, epoch)
}

fn diagnose(epoch: &Path, out: &Path, segmenter: Option<&str>) -> Vec<String> {
    let mut args: Vec<String> = [
        "diagnose",
        "--asset",
        "b",
        "--epoch",
        DATE,
        "--ground-truth",
        epoch.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec();
    if let Some(s) = segmenter {
        args.extend(["--segmenter".to_string(), s.to_string()]);
    }
    args
}

/// The `segmentation` parameter of the job behind main's head.
fn recorded_segmentation(store: &Path) -> String {
    let store = Store::open(store).unwrap();
    let head = store
        .get_ref("b", RefKind::Branch, "main")
        .unwrap()
        .unwrap();
    let job = store.version(&head).unwrap().job.unwrap();
    assert_eq!(job.kind, "diagnose");
    job.parameters
        .iter()
        .find(|p| p.name == "segmentation")
        .map(|p| p.value.clone())
        .expect("the diagnose job records its segmentation")
}

fn run(store: &Path, args: &[String], env: &[(&str, &Path)]) -> Output {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    twinvault(store, &args, env)
}

#[test]
fn diagnose_runs_the_segmenter_it_is_given_and_records_it() {
    let tmp = tempfile::tempdir().unwrap();
    let (store, epoch) = ingested(tmp.path());
    let out = tmp.path().join("out");

    let classical = ok(run(&store, &diagnose(&epoch, &out, None), &[]), "diagnose");
    assert_eq!(classical["segmenter"], "classical", "the default");
    assert_eq!(recorded_segmentation(&store), "classical");

    let onnx = ok(
        run(&store, &diagnose(&epoch, &out, Some("onnx")), &[]),
        "diagnose --segmenter onnx",
    );
    println!(
        "classical: {} detections, {} defects; onnx: {} detections, {} defects",
        classical["detections"],
        classical["defects"].as_array().map_or(0, Vec::len),
        onnx["detections"],
        onnx["defects"].as_array().map_or(0, Vec::len)
    );
    assert_eq!(onnx["segmenter"], "onnx");
    assert!(
        onnx["segmentation"]
            .as_str()
            .is_some_and(|s| s.contains("ONNX Runtime")),
        "{}",
        onnx["segmentation"]
    );
    assert_eq!(recorded_segmentation(&store), "onnx");
    // Other parameters, another job: a version of its own, not the classical one again.
    assert_eq!(onnx["created"], true);
    assert_ne!(onnx["version"], classical["version"]);
    let markdown = std::fs::read_to_string(onnx["markdown"].as_str().unwrap()).unwrap();
    assert!(
        markdown.contains("Segmentation: onnx backend"),
        "{markdown}"
    );
}

#[test]
fn diagnose_names_what_the_onnx_segmenter_lacks() {
    let tmp = tempfile::tempdir().unwrap();
    let (store, epoch) = ingested(tmp.path());
    let args = diagnose(&epoch, &tmp.path().join("out"), Some("onnx"));

    let absent = tmp.path().join("no-such-libonnxruntime.so");
    let err = one_line_error(&run(&store, &args, &[("ORT_DYLIB_PATH", &absent)]));
    assert!(
        err.contains("--segmenter onnx")
            && err.contains("ORT_DYLIB_PATH")
            && err.contains(&absent.display().to_string())
            && err.contains("tools/setup.sh"),
        "{err}"
    );

    // A model folder with the manifest but not the model it lists.
    let models = tmp.path().join("models");
    std::fs::create_dir_all(&models).unwrap();
    std::fs::copy(
        Path::new(twinvault_diagnose::segment::MODEL_DIR).join("MANIFEST.json"),
        models.join("MANIFEST.json"),
    )
    .unwrap();
    let err = one_line_error(&run(
        &store,
        &args,
        &[("TWINVAULT_CRACK_MODEL_DIR", &models)],
    ));
    let missing = models.join(twinvault_diagnose::segment::FINAL_MODEL);
    assert!(
        err.contains("--segmenter onnx") && err.contains(&missing.display().to_string()),
        "{err}"
    );

    let mut bogus = args.clone();
    *bogus.last_mut().unwrap() = "unet".into();
    let err = one_line_error(&run(&store, &bogus, &[]));
    assert!(err.contains("--segmenter") && err.contains("unet"), "{err}");
    // Nothing was committed by the failed runs.
    let store = Store::open(&store).unwrap();
    assert_eq!(store.get_ref("b", RefKind::Branch, "main").unwrap(), None);
}

/// The `retriever` parameter of the job behind main's head, if there is a head.
fn recorded_retriever(store: &Path) -> Option<String> {
    let store = Store::open(store).unwrap();
    let head = store.get_ref("b", RefKind::Branch, "main").unwrap()?;
    let job = store.version(&head).unwrap().job.unwrap();
    job.parameters
        .iter()
        .find(|p| p.name == "retriever")
        .map(|p| p.value.clone())
}

#[test]
fn diagnose_cites_through_the_retriever_it_is_given() {
    let tmp = tempfile::tempdir().unwrap();
    let (store, epoch) = ingested(tmp.path());
    let out = tmp.path().join("out");
    let with = |retriever: &str| {
        let mut args = diagnose(&epoch, &out, None);
        args.extend(["--retriever".to_string(), retriever.to_string()]);
        args
    };
    // No LanceDB table yet: one line that says how to make one, and no version.
    let err = one_line_error(&run(&store, &with("lance"), &[]));
    assert!(err.contains("twinvault ingest kb"), "{err}");
    assert_eq!(recorded_retriever(&store), None);

    let kb = Path::new(env!("CARGO_MANIFEST_DIR")).join("../diagnose/data/knowledge");
    let ingest = ["ingest", "kb", kb.to_str().unwrap()];
    ok(twinvault(&store, &ingest, &[]), "ingest kb");
    for (flag, name) in [("lance", "minilm-lance"), ("hybrid", "hybrid-rrf")] {
        let got = ok(run(&store, &with(flag), &[]), flag);
        assert_eq!(got["retriever"], name);
        assert_eq!(recorded_retriever(&store).as_deref(), Some(name));
    }
    // (This epoch's frames are too small for defects: what each retriever
    // cites is Table 4's, `twinvault bench diagnose --parts table4`.)
}
