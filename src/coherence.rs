pub fn run(_a: CoherenceArgs) -> anyhow::Result<()> { Ok(()) } #[derive(clap::Args, Debug)] pub struct CoherenceArgs {}
