//! The strict check builds no tree: judging a text of megabytes that the fast path leaves to it
//! does not raise the process's peak resident memory by as much as the text (a tree of small
//! elements is several times the text). Alone in its test binary, so that no other test's memory
//! reaches the peak; Linux only (it reads `/proc/self/status`).

#![cfg(target_os = "linux")]

use bt_validate::checks::strict::full_check;

/// The process's peak resident memory so far, in KiB (`VmHWM`).
fn peak_rss_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let line = status.lines().find(|l| l.starts_with("VmHWM:")).expect("a VmHWM line");
    line.split_whitespace().nth(1).and_then(|kib| kib.parse().ok()).expect("VmHWM in kB")
}

#[test]
fn the_strict_check_holds_no_tree() {
    let body = "<Action ID=\"GRASP\" obj=\"cup\"/>\n".repeat(400_000);
    // A byte-order mark, a DTD with an entity, CDATA and a non-ASCII name: all outside the
    // simple subset, so the full check reads every byte.
    let text = format!(
        "\u{feff}<?xml version=\"1.0\"?><!DOCTYPE root [<!ENTITY obj \"cup\">]>\n<root><Séquence a=\"&obj;\"><![CDATA[x]]>{body}</Séquence></root>"
    );
    drop(body);
    let before = peak_rss_kib();
    assert!(full_check(&text).is_none());
    let rise = (peak_rss_kib() - before) * 1024;
    let size = text.len() as u64;
    assert!(rise < size / 4, "the peak rose by {rise} bytes for a text of {size} bytes");
}
