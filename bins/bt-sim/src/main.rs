//! `bt-sim`: run behaviour trees in the symbolic BEHAVIOR-1K world (in progress).

fn main() {
    eprintln!("bt-sim: not implemented yet");
    std::process::exit(2);
}
