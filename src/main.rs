use clap::Parser;

fn main() {
    // Die quietly when the reader of stdout goes away (`ridepop … | head`), as Unix tools do,
    // instead of panicking on a broken pipe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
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
