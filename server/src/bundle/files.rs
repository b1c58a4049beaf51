//! Reading a bundle's folder: the manifest, then exactly the files it names, each a
//! regular file inside the folder, sizes checked against the manifest and the limits
//! before any file is read.

use std::collections::BTreeMap;
use std::io::Read as _;
use std::path::{Component, Path};

use anyhow::{Context as _, bail};

use super::check::Limits;
use super::{BundleFile, BundleRun, MANIFEST, Manifest};

/// The manifest and the bytes of every file it names, by bundle path.
pub fn read_dir(dir: &Path, limits: &Limits) -> anyhow::Result<(Manifest, BTreeMap<String, Vec<u8>>)> {
    let text = read_regular(dir, MANIFEST, limits.max_manifest_bytes, None)?;
    let manifest: Manifest =
        serde_json::from_slice(&text).with_context(|| format!("{}", dir.join(MANIFEST).display()))?;
    let named: Vec<&BundleFile> = manifest.runs.iter().flat_map(BundleRun::files).collect();
    let declared: u64 = named.iter().map(|file| file.bytes).sum();
    if limits.max_file_bytes < declared {
        bail!("{}: its files hold {declared} bytes; a bundle holds at most {}", dir.display(), limits.max_file_bytes);
    }
    let mut files = BTreeMap::new();
    for file in named {
        let bytes = read_regular(dir, &file.path, file.bytes, Some(file.bytes))?;
        if files.insert(file.path.clone(), bytes).is_some() {
            bail!("{}: {} is named twice", dir.display(), file.path);
        }
    }
    Ok((manifest, files))
}

/// The bundle at `dir` as `POST /v1/imports` takes it.
pub fn import_body(dir: &Path, limits: &Limits) -> anyhow::Result<crate::http::ImportBody> {
    let (manifest, files) = read_dir(dir, limits)?;
    let engine = base64::engine::general_purpose::STANDARD;
    Ok(crate::http::ImportBody {
        manifest: serde_json::to_value(&manifest).context("serialising the manifest")?,
        files: files.into_iter().map(|(path, bytes)| (path, base64::Engine::encode(&engine, bytes))).collect(),
    })
}

/// The bytes of `dir/path`: a relative `/`-separated path of plain names, through no
/// symbolic link, to a regular file of at most `max` bytes (exactly `expected` if given).
fn read_regular(dir: &Path, path: &str, max: u64, expected: Option<u64>) -> anyhow::Result<Vec<u8>> {
    let plain = Path::new(path).components().all(|part| matches!(part, Component::Normal(_)));
    if path.is_empty() || !plain || path.contains('\\') {
        bail!("{}: {path:?} is not a path inside the bundle", dir.display());
    }
    let mut full = dir.to_path_buf();
    for part in path.split('/') {
        full.push(part);
        let meta = std::fs::symlink_metadata(&full).with_context(|| format!("{}", full.display()))?;
        if meta.file_type().is_symlink() {
            bail!("{} is a symbolic link; a bundle holds plain files", full.display());
        }
    }
    let meta = std::fs::metadata(&full).with_context(|| format!("{}", full.display()))?;
    if !meta.is_file() {
        bail!("{} is not a regular file", full.display());
    }
    match expected {
        Some(bytes) if meta.len() != bytes => {
            bail!("{} holds {} bytes, not the manifest's {bytes} (truncated?)", full.display(), meta.len())
        }
        _ if max < meta.len() => bail!("{} holds {} bytes, more than {max}", full.display(), meta.len()),
        _ => {}
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(&full)
        .and_then(|file| file.take(max + 1).read_to_end(&mut bytes))
        .with_context(|| format!("reading {}", full.display()))?;
    Ok(bytes)
}
