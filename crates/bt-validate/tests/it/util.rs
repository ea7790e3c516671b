//! Shared helpers: loading JSONL fixtures and comparing verdicts.

use bt_validate::{Options, Report, Validator};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The committed oracle goldens.
pub fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// The reference data file `name`: `data/reference/<name>`, or `$MMBT_REFERENCE_DATA/<name>`
/// when that variable names another copy.
pub fn reference_data(name: &str) -> PathBuf {
    std::env::var_os("MMBT_REFERENCE_DATA").map_or_else(|| workspace().join("data/reference"), PathBuf::from).join(name)
}

/// Reads a JSONL file.
pub fn jsonl(path: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().filter(|l| !l.trim().is_empty()).map(|l| serde_json::from_str(l).expect("valid JSONL")).collect()
}

/// The PAL v1 validator with no allowed-list restriction.
pub fn validator() -> Validator {
    Validator::new(bt_core::Registry::pal_v1(), Options::default())
}

/// The BT.CPP error family of a report's first load error (`None` when it loads).
pub fn family(report: &Report) -> Option<&'static str> {
    report.load_error().map(|d| d.code.family())
}

/// One oracle golden: the case and what BT.CPP and expat said.
pub struct Golden {
    pub id: String,
    pub xml: String,
    pub loads: bool,
    pub family: Option<String>,
    pub xml_valid: bool,
}

/// Reads oracle goldens (`{"id","xml","loads","family","xml_valid"}`).
pub fn goldens(path: &Path) -> Vec<Golden> {
    jsonl(path)
        .into_iter()
        .map(|v| Golden {
            id: v["id"].as_str().expect("id").to_owned(),
            xml: v["xml"].as_str().expect("xml").to_owned(),
            loads: v["loads"].as_bool().expect("loads"),
            family: v["family"].as_str().map(str::to_owned),
            xml_valid: v["xml_valid"].as_bool().expect("xml_valid"),
        })
        .collect()
}

/// Compares bt-validate with the goldens; returns one line per disagreement.
pub fn disagreements(goldens: &[Golden]) -> Vec<String> {
    let validator = validator();
    let mut out = Vec::new();
    for g in goldens {
        let report = validator.validate(&g.xml);
        if report.btcpp_valid != g.loads {
            out.push(format!(
                "{}: btcpp_valid={} but BT.CPP loads={} ({:?}) first={:?}",
                g.id,
                report.btcpp_valid,
                g.loads,
                g.family,
                report.load_error().map(|d| &d.message)
            ));
        } else if !g.loads && family(&report) != g.family.as_deref() {
            out.push(format!(
                "{}: family {:?} but BT.CPP {:?}: {:?}",
                g.id,
                family(&report),
                g.family,
                report.load_error().map(|d| &d.message)
            ));
        }
        if report.xml_valid != g.xml_valid {
            out.push(format!("{}: xml_valid={} but expat says {}", g.id, report.xml_valid, g.xml_valid));
        }
    }
    out
}
