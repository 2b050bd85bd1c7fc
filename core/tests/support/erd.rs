//! Where PyPI's example-robot-data keeps its URDFs (third-party robots for the
//! tests): `QUADCORE_ERD_ROBOTS`, else the project's virtual environment that
//! `make setup-python` creates. Shared by the core's and the page's tests.

/// The path of `relative` under the robots folder; panics with what to run when it is missing.
pub fn erd_robot(relative: &str) -> std::path::PathBuf {
    let root = std::env::var("QUADCORE_ERD_ROBOTS")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(
                "../.venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots",
            )
        });
    let path = root.join(relative);
    assert!(
        path.exists(),
        "{} is missing: run `make setup-python` (or set QUADCORE_ERD_ROBOTS)",
        path.display()
    );
    path
}
