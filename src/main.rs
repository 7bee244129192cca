//! The `mirror` command-line tool.
fn main() {
    println!("mirror: work in progress");
}
