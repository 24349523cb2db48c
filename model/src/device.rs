//! Device selection from config: `cpu` (the default everywhere), `cuda`, `cuda:N`, or `auto`
//! (CUDA when present, else CPU).

use tch::Device;

use crate::ModelError;

/// Parses a device name. Asking for CUDA on a machine without it is an error, not a silent CPU run.
pub fn parse_device(name: &str) -> Result<Device, ModelError> {
    let err = |why: &str| ModelError::Device(name.to_string(), why.to_string());
    match name.trim() {
        "cpu" => Ok(Device::Cpu),
        "auto" => Ok(Device::cuda_if_available()),
        "cuda" | "gpu" => {
            if tch::Cuda::is_available() {
                Ok(Device::Cuda(0))
            } else {
                Err(err("CUDA is not available on this machine (use cpu or auto)"))
            }
        }
        other => match other.strip_prefix("cuda:").map(str::parse::<usize>) {
            Some(Ok(i)) if (i as i64) < tch::Cuda::device_count() => Ok(Device::Cuda(i)),
            Some(Ok(_)) => Err(err(&format!("only {} CUDA device(s) here", tch::Cuda::device_count()))),
            _ => Err(err("expected cpu, cuda, cuda:N or auto")),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_bad_ones_are_explained() {
        assert_eq!(parse_device("cpu").unwrap(), Device::Cpu);
        assert!(parse_device("auto").is_ok());
        assert!(parse_device("tpu").unwrap_err().to_string().contains("expected cpu"));
        if !tch::Cuda::is_available() {
            assert!(parse_device("cuda").unwrap_err().to_string().contains("not available"));
        }
    }
}
