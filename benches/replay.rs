//! criterion benchmark placeholder (filled by its issue).
fn main() {}
