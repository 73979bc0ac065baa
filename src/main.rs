fn main() {
    // Die quietly when the reader of stdout goes away (`ridepop … | head`), as Unix tools do,
    // instead of panicking on a broken pipe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set" on headless
    // machines while wgpu enumerates adapters; that reads like one of our errors. Give them a
    // private directory when the session has none (before any thread starts).
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir = std::env::temp_dir().join("ridepop-runtime");
        if std::fs::create_dir_all(&dir).is_ok() {
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
    let cli = ridepop::cli::Cli::from_env();
    if let Err(e) = ridepop::cli::run(cli) {
        // A signal stopped a run after writing its outputs: a note, and the shell's status.
        if let Some(note) = e.downcast_ref::<ridepop::cli::interrupt::Interrupted>() {
            eprintln!("{note}");
            std::process::exit(note.status());
        }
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
