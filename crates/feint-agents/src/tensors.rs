//! Named tensor files: safetensors on disk (little-endian f32 / f64),
//! written atomically, with errors that name the file and the fix; a NaN or
//! infinite value is refused on reading. Used for checkpoints of trained
//! policies and their training state.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum TensorError {
    #[error("cannot read {file}: {source}\n  fix: check the path; a run directory holds checkpoint.safetensors")]
    Io { file: PathBuf, source: std::io::Error },
    #[error(
        "{file} is not a valid safetensors file ({reason}): the checkpoint is corrupt or truncated\n  fix: restore it from a backup or retrain"
    )]
    Corrupt { file: PathBuf, reason: String },
    #[error("{file} has no tensor `{name}`: it is not a checkpoint of this kind, or is from another feint version")]
    Missing { file: PathBuf, name: String },
    #[error("{file}: tensor `{name}` has {actual} values, expected {expected}")]
    Size { file: PathBuf, name: String, actual: usize, expected: usize },
    #[error(
        "{file}: tensor `{name}` holds {value} at index {index}: the run diverged before this checkpoint\n  fix: \
         restore an earlier copy of the run directory, or retrain"
    )]
    NonFinite { file: PathBuf, name: String, index: usize, value: f64 },
    #[error(
        "{file}: tensor `{name}` holds {value} at index {index}, but {why}: the file was altered or damaged\n  fix: \
         restore an earlier copy of the run directory, or retrain"
    )]
    Invalid { file: PathBuf, name: String, index: usize, value: f64, why: &'static str },
}

/// Tensor data: f32 for weights, f64 for running statistics.
#[derive(Debug, Clone, PartialEq)]
pub enum Data {
    F32(Vec<f32>),
    F64(Vec<f64>),
}

/// A set of named 1-D tensors.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tensors {
    map: BTreeMap<String, Data>,
    file: PathBuf,
}

impl Tensors {
    pub fn new() -> Tensors {
        Tensors::default()
    }

    pub fn put_f32(&mut self, name: &str, data: &[f32]) {
        self.map.insert(name.to_string(), Data::F32(data.to_vec()));
    }

    pub fn put_f64(&mut self, name: &str, data: &[f64]) {
        self.map.insert(name.to_string(), Data::F64(data.to_vec()));
    }

    /// Keeps only the tensors whose names `keep` accepts.
    pub fn retain(&mut self, keep: impl Fn(&str) -> bool) {
        self.map.retain(|name, _| keep(name));
    }

    /// The file the tensors were read from (empty for tensors made in memory).
    pub fn file(&self) -> &Path {
        &self.file
    }

    fn get(&self, name: &str) -> Result<&Data, TensorError> {
        self.map.get(name).ok_or_else(|| TensorError::Missing { file: self.file.clone(), name: name.to_string() })
    }

    fn check(&self, name: &str, actual: usize, expected: Option<usize>) -> Result<(), TensorError> {
        match expected {
            Some(expected) if expected != actual => {
                Err(TensorError::Size { file: self.file.clone(), name: name.to_string(), actual, expected })
            }
            _ => Ok(()),
        }
    }

    /// An f32 tensor, optionally checked to have `len` values.
    pub fn f32(&self, name: &str, len: Option<usize>) -> Result<&[f32], TensorError> {
        match self.get(name)? {
            Data::F32(v) => self.check(name, v.len(), len).map(|_| &v[..]),
            Data::F64(_) => {
                Err(TensorError::Corrupt { file: self.file.clone(), reason: format!("`{name}` is not f32") })
            }
        }
    }

    /// An f64 tensor of `len` values each at least 0 (a variance, a count):
    /// a negative one is refused naming the tensor, the index and `what` it is.
    pub fn f64_at_least_zero(&self, name: &str, len: Option<usize>, what: &'static str) -> Result<&[f64], TensorError> {
        let v = self.f64(name, len)?;
        match v.iter().position(|x| !(*x >= 0.0)) {
            Some(index) => Err(TensorError::Invalid {
                file: self.file.clone(),
                name: name.into(),
                index,
                value: v[index],
                why: what,
            }),
            None => Ok(v),
        }
    }

    /// An f64 tensor, optionally checked to have `len` values.
    pub fn f64(&self, name: &str, len: Option<usize>) -> Result<&[f64], TensorError> {
        match self.get(name)? {
            Data::F64(v) => self.check(name, v.len(), len).map(|_| &v[..]),
            Data::F32(_) => {
                Err(TensorError::Corrupt { file: self.file.clone(), reason: format!("`{name}` is not f64") })
            }
        }
    }

    /// Serializes to safetensors bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let bytes: Vec<(String, safetensors::Dtype, Vec<u8>, usize)> = self
            .map
            .iter()
            .map(|(name, data)| match data {
                Data::F32(v) => {
                    (name.clone(), safetensors::Dtype::F32, v.iter().flat_map(|x| x.to_le_bytes()).collect(), v.len())
                }
                Data::F64(v) => {
                    (name.clone(), safetensors::Dtype::F64, v.iter().flat_map(|x| x.to_le_bytes()).collect(), v.len())
                }
            })
            .collect();
        let views = bytes.iter().map(|(name, dtype, raw, len)| {
            (
                name.as_str(),
                safetensors::tensor::TensorView::new(*dtype, vec![*len], raw).expect("sizes agree by construction"),
            )
        });
        safetensors::serialize(views, None).expect("in-memory serialization cannot fail")
    }

    /// Parses safetensors bytes (`file` is only used in error messages).
    pub fn from_bytes(bytes: &[u8], file: &Path) -> Result<Tensors, TensorError> {
        let corrupt = |reason: String| TensorError::Corrupt { file: file.to_path_buf(), reason };
        let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| corrupt(e.to_string()))?;
        let mut map = BTreeMap::new();
        for (name, view) in st.tensors() {
            let raw = view.data();
            let data = match view.dtype() {
                safetensors::Dtype::F32 => {
                    Data::F32(raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect())
                }
                safetensors::Dtype::F64 => {
                    Data::F64(raw.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect())
                }
                other => return Err(corrupt(format!("tensor `{name}` has unsupported dtype {other:?}"))),
            };
            let bad = match &data {
                Data::F32(v) => v.iter().position(|x| !x.is_finite()).map(|i| (i, f64::from(v[i]))),
                Data::F64(v) => v.iter().position(|x| !x.is_finite()).map(|i| (i, v[i])),
            };
            if let Some((index, value)) = bad {
                return Err(TensorError::NonFinite { file: file.to_path_buf(), name, index, value });
            }
            map.insert(name, data);
        }
        Ok(Tensors { map, file: file.to_path_buf() })
    }

    pub fn load(file: &Path) -> Result<Tensors, TensorError> {
        let bytes = std::fs::read(file).map_err(|source| TensorError::Io { file: file.to_path_buf(), source })?;
        Tensors::from_bytes(&bytes, file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let mut t = Tensors::new();
        t.put_f32("w", &[1.0, -2.5, 3.25]);
        t.put_f64("mean", &[0.1, 1e-300]);
        let bytes = t.to_bytes();
        let back = Tensors::from_bytes(&bytes, Path::new("x.safetensors")).unwrap();
        assert_eq!(back.f32("w", Some(3)).unwrap(), &[1.0, -2.5, 3.25]);
        assert_eq!(back.f64("mean", None).unwrap(), &[0.1, 1e-300]);
        assert!(matches!(back.f32("w", Some(4)), Err(TensorError::Size { .. })));
        assert!(matches!(back.f32("nope", None), Err(TensorError::Missing { .. })));
        let err = Tensors::from_bytes(&bytes[..bytes.len() - 5], Path::new("x.safetensors")).unwrap_err();
        assert!(matches!(err, TensorError::Corrupt { .. }) && err.to_string().contains("x.safetensors"), "{err}");
    }

    #[test]
    fn non_finite_values_are_refused_naming_file_and_tensor() {
        for bad in [f32::NAN, f32::INFINITY] {
            let mut t = Tensors::new();
            t.put_f32("policy.mean", &[1.0, 2.0]);
            t.put_f32("policy.logstd", &[0.0, bad]);
            let err = Tensors::from_bytes(&t.to_bytes(), Path::new("run/checkpoint.safetensors")).unwrap_err();
            let text = err.to_string();
            assert!(matches!(err, TensorError::NonFinite { index: 1, .. }), "{text}");
            assert!(text.contains("run/checkpoint.safetensors") && text.contains("`policy.logstd`"), "{text}");
        }
        let mut t = Tensors::new();
        t.put_f64("obs_rms.var", &[f64::NAN]);
        assert!(Tensors::from_bytes(&t.to_bytes(), Path::new("x")).is_err());
    }
}
