pub fn run(_json: bool, _quick: bool, _device: Option<String>) -> anyhow::Result<()> {
    anyhow::bail!("bench: not built yet")
}
