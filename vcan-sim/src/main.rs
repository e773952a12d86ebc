fn main() -> anyhow::Result<()> {
    println!("vcan-sim: not yet implemented");
    Ok(())
}
