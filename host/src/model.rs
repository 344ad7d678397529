//! The trained model in memory, its `.tdm` file, and host-side filters over it.

use crate::{config, error::count, io::write_atomic, Config, Error, Result};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::path::Path;
use tandem_core::{model, Filter, Layout, Params, Pcg32, Real, Role};

/// What training produces. Only `params` and `ensemble` (and the names in the metadata) go
/// into the model file; the rest serves the baselines, reports and summaries.
#[derive(Clone, Debug)]
pub struct Model {
    /// The config it was trained with.
    pub config: Config,
    /// The filter's parameters, in f64.
    pub params: Params<f64>,
    /// The initial ensemble, E members of N values.
    pub ensemble: Vec<f64>,
    /// Each training demo's state [0, δ̇, ℓ, w].
    pub demo_states: Vec<Vec<f64>>,
    /// Mean of the demo states.
    pub state_mean: Vec<f64>,
    /// Covariance of the demo states (N×N).
    pub state_cov: DMatrix<f64>,
    /// Mean squared fit residual per space and dof, averaged over demos.
    pub residual: Vec<Vec<f64>>,
    /// Samples of each training demo.
    pub demo_lengths: Vec<usize>,
}

/// Names carried in a model file's metadata section (JSON).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    /// Model name.
    pub name: String,
    /// Sample rate of the training demos.
    pub rate_hz: f64,
    /// Per space: name and columns.
    pub spaces: Vec<SpaceNames>,
    /// The training config's `npy_columns`: the names of a `.npy` demo's columns, so that
    /// `tandem infer` reads the arrays it was trained on. Absent from files written before it
    /// was kept, and from those of configs without it (which keeps their bytes as they were).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub npy_columns: Vec<String>,
}

/// A space's names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpaceNames {
    /// Space name.
    pub name: String,
    /// Column per dof.
    pub columns: Vec<String>,
}

impl Metadata {
    /// The JSON a model file of `config` carries, checked against the room the format keeps
    /// for it.
    ///
    /// # Errors
    /// [`Error::Training`] naming the config when its names take more than
    /// [`model::MAX_METADATA`] bytes.
    pub fn encoded(config: &Config) -> Result<Vec<u8>> {
        let meta =
            serde_json::to_vec(&Self::of(config)).map_err(|e| Error::Training(e.to_string()))?;
        if meta.len() > model::MAX_METADATA {
            return Err(Error::Training(format!(
                "config `{}`: its space and column names (and npy_columns) take {} bytes in a \
                 model file, which keeps {} for them; use shorter names",
                config.name,
                meta.len(),
                model::MAX_METADATA
            )));
        }
        Ok(meta)
    }

    /// The names of a config.
    pub fn of(config: &Config) -> Self {
        Self {
            name: config.name.clone(),
            rate_hz: config.rate_hz,
            spaces: config
                .spaces
                .iter()
                .map(|s| SpaceNames {
                    name: s.name.clone(),
                    columns: s.columns.clone(),
                })
                .collect(),
            npy_columns: config.npy_columns.clone(),
        }
    }

    /// Checks that the names fit `layout`, a name per space and a column per dof, and are
    /// names a config may give: each column once, no control character in a model or space
    /// name, no `C` beside `C_var` in a task or joint space, `npy_columns` each once. (An
    /// observed column named twice had been read into two dofs, the other never, with exit 0.)
    ///
    /// # Errors
    /// What does not fit, for [`Error::Metadata`].
    pub fn check<T: Real>(&self, layout: &Layout<T>) -> Result<(), String> {
        self.fits(layout)?;
        config::printable("", &self.name)?;
        for (g, (space, names)) in layout.spaces.iter().zip(&self.spaces).enumerate() {
            let at = format!("space {} (`{}`)", g + 1, names.name);
            config::printable(&format!("space {}: ", g + 1), &names.name)?;
            config::check_columns(&at, space.role, &names.columns)?;
        }
        let spaces: Vec<(&str, &[String])> = self
            .spaces
            .iter()
            .map(|s| (s.name.as_str(), s.columns.as_slice()))
            .collect();
        config::check_across_spaces(&spaces)?;
        config::check_npy_columns(&self.npy_columns)
    }

    /// A name per space and a column per dof of `layout`.
    fn fits<T: Real>(&self, layout: &Layout<T>) -> Result<(), String> {
        if self.spaces.len() != layout.spaces.len() {
            return Err(format!(
                "names {}, the model has {}",
                count(self.spaces.len(), "space"),
                layout.spaces.len()
            ));
        }
        for (g, (space, names)) in layout.spaces.iter().zip(&self.spaces).enumerate() {
            if names.columns.len() != usize::from(space.dofs) {
                return Err(format!(
                    "space {} (`{}`) names {}, the model's space has {}",
                    g + 1,
                    names.name,
                    count(names.columns.len(), "column"),
                    count(usize::from(space.dofs), "dof")
                ));
            }
        }
        Ok(())
    }

    /// Observed columns in state order, given the layout's roles.
    pub fn observed_columns<T: Real>(&self, layout: &Layout<T>) -> Vec<String> {
        layout
            .spaces
            .iter()
            .zip(&self.spaces)
            .filter(|(s, _)| s.role == Role::Observed)
            .flat_map(|(_, n)| n.columns.clone())
            .collect()
    }

    /// Columns of the space with `role`, if there is one.
    pub fn columns_of<T: Real>(&self, layout: &Layout<T>, role: Role) -> Vec<String> {
        layout
            .spaces
            .iter()
            .zip(&self.spaces)
            .find(|(s, _)| s.role == role)
            .map(|(_, n)| n.columns.clone())
            .unwrap_or_default()
    }
}

impl Model {
    /// State length N.
    pub fn n(&self) -> usize {
        self.params.layout.state_len()
    }

    /// Ensemble size E.
    pub fn e(&self) -> usize {
        usize::from(self.params.members)
    }

    /// Observed dofs M.
    pub fn m(&self) -> usize {
        self.params.layout.observed_len()
    }

    /// The model file's bytes in scalar `T`.
    ///
    /// # Errors
    /// [`Error::Training`] when core refuses to encode the parameters.
    pub fn to_bytes<T: Real>(&self) -> Result<Vec<u8>> {
        let params: Params<T> = self.params.cast();
        let ensemble: Vec<T> = self.ensemble.iter().map(|&v| T::from_f64(v)).collect();
        let meta = Metadata::encoded(&self.config)?;
        let len = model::encoded_len_with_metadata(&params, meta.len())
            .map_err(|e| Error::Training(format!("encode: {e}")))?;
        let mut out = vec![0u8; len];
        model::encode_with_metadata(&params, &ensemble, &meta, &mut out)
            .map_err(|e| Error::Training(format!("encode: {e}")))?;
        Ok(out)
    }

    /// The model file's bytes in the config's scalar type.
    ///
    /// # Errors
    /// As [`Model::to_bytes`].
    pub fn file_bytes(&self) -> Result<Vec<u8>> {
        if self.config.scalar == "f64" {
            self.to_bytes::<f64>()
        } else {
            self.to_bytes::<f32>()
        }
    }

    /// Writes the model file atomically.
    ///
    /// # Errors
    /// As [`Model::to_bytes`], or [`Error::Io`].
    pub fn save(&self, path: &Path) -> Result<usize> {
        let bytes = self.file_bytes()?;
        write_atomic(path, &bytes)?;
        Ok(bytes.len())
    }

    /// A host filter on this model in scalar `T`.
    ///
    /// # Errors
    /// [`Error::Training`] when core refuses the parameters.
    pub fn filter<T: Real>(&self) -> Result<HostFilter<T>> {
        let params: Params<T> = self.params.cast();
        let ensemble: Vec<T> = self.ensemble.iter().map(|&v| T::from_f64(v)).collect();
        let (n, e, m) = (self.n(), self.e(), self.m());
        Filter::new(
            params,
            (ensemble, vec![T::ZERO; e * m], vec![T::ZERO; m * n]),
        )
        .map_err(|err| Error::Training(format!("filter: {err}")))
    }
}

/// A filter whose storage lives in vectors on the heap.
pub type HostFilter<T> = Filter<T, (Vec<T>, Vec<T>, Vec<T>), Pcg32>;

/// A model file read back: the scalar it was written in and its names.
#[derive(Debug)]
pub struct ModelFile {
    /// The raw bytes (checked).
    pub bytes: Vec<u8>,
    /// The header.
    pub header: model::Header,
    /// The names, if the file has them.
    pub metadata: Option<Metadata>,
    /// The demos' rate: the body's (format version 3, what the firmware checks at boot), else
    /// the metadata's; `None` when the file says neither (a version 1 or 2 file, or a rate of
    /// `None`, without metadata).
    pub rate_hz: Option<f64>,
}

impl ModelFile {
    /// Reads and checks a model file.
    ///
    /// # Errors
    /// [`Error::Io`], [`Error::Model`] with the decoder's reason, [`Error::Metadata`].
    pub fn read(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(crate::error::io(path))?;
        Self::read_from(file, path)
    }

    /// As [`ModelFile::read`], from `reader`. A file whose header is not a model's is refused
    /// from its first [`model::HEADER_LEN`] bytes, without reading the rest
    /// ([`model::is_foreign`]).
    ///
    /// # Errors
    /// As [`ModelFile::read`].
    pub fn read_from(mut reader: impl std::io::Read, path: &Path) -> Result<Self> {
        use std::io::Read as _;
        let mut bytes = Vec::new();
        let head = model::HEADER_LEN as u64;
        reader
            .by_ref()
            .take(head)
            .read_to_end(&mut bytes)
            .map_err(crate::error::io(path))?;
        if model::is_foreign(&bytes) {
            return Err(Error::Model {
                path: path.to_path_buf(),
                source: tandem_core::Error::Magic,
            });
        }
        reader
            .read_to_end(&mut bytes)
            .map_err(crate::error::io(path))?;
        Self::from_bytes(bytes, path)
    }

    /// Checks model bytes; `path` is for messages.
    ///
    /// # Errors
    /// As [`ModelFile::read`].
    pub fn from_bytes(bytes: Vec<u8>, path: &Path) -> Result<Self> {
        let model_err = |source| Error::Model {
            path: path.to_path_buf(),
            source,
        };
        let header = model::read_header(&bytes).map_err(model_err)?;
        let meta = model::metadata(&bytes).map_err(model_err)?;
        let metadata = if meta.is_empty() {
            None
        } else {
            Some(serde_json::from_slice(meta).map_err(|e| Error::Metadata {
                path: path.to_path_buf(),
                message: if e.is_data() {
                    format!("JSON, but not the metadata tandem writes ({e})")
                } else {
                    format!("not JSON ({e})")
                },
            })?)
        };
        let mut file = Self {
            bytes,
            header,
            metadata,
            rate_hz: None,
        };
        // Decode once in full so every error shows up here, not at the first step, names that
        // do not fit the layout included (every command pairs names with spaces and dofs).
        let rate = if file.header.scalar == 8 {
            file.check::<f64>(path)?
        } else {
            file.check::<f32>(path)?
        };
        file.rate_hz = rate
            .map(|r| f64::from(r) / 1000.0)
            .or(file.metadata.as_ref().map(|m| m.rate_hz));
        Ok(file)
    }

    /// The file decoded in scalar `T` and its names checked against the layout: the body's
    /// rate.
    fn check<T: Real>(&self, path: &Path) -> Result<Option<u32>> {
        let filter = self.filter::<T>(path)?;
        self.check_names(filter.layout(), path)?;
        Ok(filter.params().rate_millihertz)
    }

    /// [`Metadata::check`] of the file's names, if it has any, against `layout`.
    fn check_names<T: Real>(&self, layout: &Layout<T>, path: &Path) -> Result<()> {
        match &self.metadata {
            Some(meta) => meta.check(layout).map_err(|message| Error::Metadata {
                path: path.to_path_buf(),
                message,
            }),
            None => Ok(()),
        }
    }

    /// A filter on the file in scalar `T` (which must be the file's).
    ///
    /// # Errors
    /// [`Error::Model`].
    pub fn filter<T: Real>(&self, path: &Path) -> Result<HostFilter<T>> {
        let (n, e, m) = (
            self.header.n as usize,
            self.header.e as usize,
            self.header.m as usize,
        );
        let model_err = |source| Error::Model {
            path: path.to_path_buf(),
            source,
        };
        // Bound the allocations before the body is read to confirm the header's sizes: E·N
        // values must be in the file (each member holds at least one), and no model observes
        // more than MAX_DOFS dofs a sample.
        if n.saturating_mul(e.max(1)) > self.bytes.len() || m > tandem_core::MAX_DOFS {
            return Err(model_err(tandem_core::Error::Body));
        }
        let buffers = (
            vec![T::ZERO; e * n],
            vec![T::ZERO; e * m],
            vec![T::ZERO; m * n],
        );
        Filter::from_model(&self.bytes, buffers).map_err(model_err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gives `bytes`, then fails every read: a file whose rest must not be read.
    struct HeaderOnly(std::io::Cursor<Vec<u8>>);

    impl std::io::Read for HeaderOnly {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            match self.0.read(buf)? {
                0 => Err(std::io::Error::other("read past the header")),
                n => Ok(n),
            }
        }
    }

    #[test]
    fn a_foreign_file_is_refused_from_its_header_without_reading_the_rest() {
        // A 2 GB file that is not a model had been read whole (2.1 GB of memory, 12 s) to say
        // "bad magic bytes".
        let path = Path::new("big.bin");
        let foreign = HeaderOnly(std::io::Cursor::new(vec![
            0x42;
            tandem_core::model::HEADER_LEN
        ]));
        let err = ModelFile::read_from(foreign, path).unwrap_err();
        assert!(
            matches!(
                err,
                Error::Model {
                    source: tandem_core::Error::Magic,
                    ..
                }
            ),
            "{err}"
        );
        // A model is read whole, as before.
        let config = Config::built_in("handwriting").unwrap();
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        let bytes = crate::train::train(&data.train, &config)
            .unwrap()
            .file_bytes()
            .unwrap();
        let file = ModelFile::read_from(std::io::Cursor::new(bytes.clone()), path).unwrap();
        assert_eq!(file.bytes, bytes);
        // A model whose magic bytes are damaged but not its length reads whole, and is the
        // checksum's to refuse, as before.
        let mut damaged = bytes;
        damaged[0] ^= 1;
        let err = ModelFile::read_from(std::io::Cursor::new(damaged), path).unwrap_err();
        assert!(
            matches!(
                err,
                Error::Model {
                    source: tandem_core::Error::Checksum,
                    ..
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn metadata_that_does_not_fit_the_layout_is_refused() {
        let config = Config::built_in("handover").unwrap();
        let mut meta = Metadata::of(&config);
        let layout = crate::train::layout(&config);
        assert_eq!(meta.check(&layout), Ok(()));
        meta.spaces[1].columns.pop();
        assert_eq!(
            meta.check(&layout),
            Err("space 2 (`baton`) names 2 columns, the model's space has 3 dofs".into())
        );
        meta.spaces.pop();
        assert_eq!(
            meta.check(&layout),
            Err("names 2 spaces, the model has 3".into())
        );
        meta.spaces.pop();
        assert_eq!(
            meta.check(&layout),
            Err("names 1 space, the model has 3".into())
        );
        let mut one = config.clone();
        one.spaces.truncate(1);
        one.spaces[0].columns.truncate(1);
        assert_eq!(
            meta.check(&crate::train::layout(&one)),
            Err("space 1 (`taker`) names 3 columns, the model's space has 1 dof".into())
        );
    }

    /// Metadata that is not JSON says so (it had given serde's bare `expected value at line 1
    /// column 1`, for FORMAT.md's example too).
    #[test]
    fn metadata_that_is_not_json_is_named_as_such() {
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        let config = Config::built_in("handwriting").unwrap();
        let model = crate::train(&data.train, &config).unwrap();
        let params: Params<f32> = model.params.cast();
        let ensemble: Vec<f32> = model.ensemble.iter().map(|&v| v as f32).collect();
        for (meta, says) in [
            (
                &b"demo of 2023"[..],
                "model metadata: not JSON (expected value at line 1 column 1)",
            ),
            (
                b"{\"spaces\": 3}",
                "model metadata: JSON, but not the metadata tandem writes (invalid type",
            ),
        ] {
            let mut out = vec![0u8; model::encoded_len_with_metadata(&params, meta.len()).unwrap()];
            model::encode_with_metadata(&params, &ensemble, meta, &mut out).unwrap();
            let err = ModelFile::from_bytes(out, Path::new("m.tdm"))
                .unwrap_err()
                .to_string();
            assert!(err.starts_with(&format!("m.tdm: {says}")), "{err}");
        }
    }

    #[test]
    fn a_file_whose_names_do_not_fit_its_layout_is_refused_at_load() {
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        let config = Config::built_in("handwriting").unwrap();
        let mut model = crate::train(&data.train, &config).unwrap();
        ModelFile::from_bytes(model.file_bytes().unwrap(), Path::new("m.tdm")).unwrap();
        // The names written come from the config: one column short of the layout's dofs.
        model.config.spaces[1].columns.push("extra".into());
        let Err(err) = ModelFile::from_bytes(model.file_bytes().unwrap(), Path::new("m.tdm"))
        else {
            panic!("names that do not fit the layout were accepted at load");
        };
        assert!(matches!(err, Error::Metadata { .. }), "{err}");
        assert!(err.to_string().contains("names 2 columns"), "{err}");
    }

    #[test]
    fn names_a_config_may_not_give_are_refused_in_a_model_file_too() {
        // An edited file whose observed columns named `obj_x` twice had been read into two
        // dofs, `obj_y` never, with exit 0; a control character in its name reached the
        // terminal from `tandem inspect`.
        let data = crate::datasets::generate_sized("ur5", 1, 6).unwrap();
        let config = Config::built_in("ur5").unwrap();
        let model = crate::train(&data.train, &config).unwrap();
        type Edit = fn(&mut Config);
        let cases: [(Edit, &str); 6] = [
            (
                |c| c.spaces[0].columns[1] = "obj_x".into(),
                "space 1 (`object`): column `obj_x` is named twice (columns 1 and 2)",
            ),
            (
                |c| c.spaces[1].columns[0] = "obj_z".into(),
                "column `obj_z` is named twice: space 1 (`object`) column 3 and space 2 \
                 (`end-effector`) column 1",
            ),
            (
                |c| c.name = "ur\u{1b}[2J5".into(),
                "name `ur\\u{1b}[2J5` holds a control character",
            ),
            (
                |c| c.spaces[2].name = "object".into(),
                "spaces 1 and 3 are both named `object`",
            ),
            (
                |c| c.spaces[2].columns[1] = "q1_var".into(),
                "columns `q1` and `q1_var` would share infer's column",
            ),
            (
                |c| c.npy_columns = vec!["a".into(), "a".into()],
                "npy_columns: `a` is named twice",
            ),
        ];
        for (edit, needle) in cases {
            let mut edited = model.clone();
            edit(&mut edited.config);
            let Err(err) = ModelFile::from_bytes(edited.file_bytes().unwrap(), Path::new("m.tdm"))
            else {
                panic!("accepted: {needle}");
            };
            assert!(matches!(err, Error::Metadata { .. }), "{err}");
            let text = err.to_string();
            assert!(
                text.starts_with("m.tdm: ") && text.contains(needle),
                "{text}"
            );
        }
    }

    #[test]
    fn a_header_whose_sizes_no_layout_has_is_an_error_not_an_allocation() {
        // A checksum-valid file whose header claims M = 2^31 + 3 (or N or E beyond what the
        // file holds): the buffers sized from it had been allocated before the body was read
        // (`memory allocation of 51539607624 bytes failed`, abort).
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        let config = Config::built_in("handwriting").unwrap();
        let good = crate::train(&data.train, &config)
            .unwrap()
            .file_bytes()
            .unwrap();
        for (at, value) in [(24, 0x8000_0003u32), (16, 0x0100_0000), (20, 0x0100_0000)] {
            let mut bytes = good.clone();
            bytes[at..at + 4].copy_from_slice(&value.to_le_bytes());
            let end = bytes.len() - 4;
            let crc = tandem_core::crc32(&bytes[..end]);
            bytes[end..].copy_from_slice(&crc.to_le_bytes());
            let Err(err) = ModelFile::from_bytes(bytes, Path::new("m.tdm")) else {
                panic!("a header size of {value} at offset {at} was accepted");
            };
            assert!(matches!(err, Error::Model { .. }), "{err}");
            assert!(err.to_string().starts_with("m.tdm: "), "{err}");
        }
    }

    #[test]
    fn names_too_long_for_the_model_file_are_named_before_training() {
        // Names whose JSON passes the format's 4096 bytes (a user's 112 mocap columns did):
        // training ran to the end, then said `encode: model file body is malformed`.
        let data = crate::datasets::generate_sized("handwriting", 1, 6).unwrap();
        let mut config = Config::built_in("handwriting").unwrap();
        config.spaces[0].columns = vec![format!("{:-<4200}", "x")];
        let Err(err) = crate::train(&data.train, &config) else {
            panic!("names beyond the metadata limit trained");
        };
        let text = err.to_string();
        assert!(text.contains("names"), "{text}");
        assert!(text.contains("keeps 4096 for them"), "{text}");
        assert!(!text.contains("malformed"), "{text}");
    }

    #[test]
    fn metadata_without_npy_columns_still_reads_and_csv_models_write_none() {
        let old = r#"{"name":"h","rate_hz":120.0,"spaces":[{"name":"a","columns":["x"]}]}"#;
        let meta: Metadata = serde_json::from_str(old).unwrap();
        assert!(meta.npy_columns.is_empty());
        // The names of a CSV-trained model are the bytes they were before npy_columns.
        assert_eq!(serde_json::to_string(&meta).unwrap(), old);
        let with = Metadata {
            npy_columns: vec!["x".into()],
            ..meta
        };
        let text = serde_json::to_string(&with).unwrap();
        assert!(text.ends_with(r#","npy_columns":["x"]}"#), "{text}");
        assert_eq!(serde_json::from_str::<Metadata>(&text).unwrap(), with);
    }
}
