use clap::Parser;

fn main() {
    let cli = ridepop::cli::Cli::parse();
    if let Err(e) = ridepop::cli::run(cli) {
        eprintln!("error: {e:#}");
        // Status 2: the GPU that was asked for is not there (scripts can fall back to the CPU).
        let no_gpu = e.chain().any(|c| {
            matches!(
                c.downcast_ref::<ridepop::error::Error>(),
                Some(ridepop::error::Error::NoGpu(_))
            )
        });
        std::process::exit(if no_gpu { 2 } else { 1 });
    }
}
