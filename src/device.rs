//! The compute device, chosen at run time by name: the same names in experiment files and on
//! the command line. `flex`, `ndarray`, `wgpu` (the adapter wgpu prefers), `wgpu:N` (the N-th
//! adapter wgpu lists), `cuda` and `cuda:N` (builds with the `cuda` feature).

use std::fmt;
use std::str::FromStr;

use burn::tensor::{Device, DeviceKind, DeviceType};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::PccnError;

/// A burn backend that pccn knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BackendKind {
    /// burn's pure-Rust CPU backend (SIMD, rayon).
    Flex,
    /// The ndarray CPU backend (deprecated by burn, kept because users ask for it).
    Ndarray,
    /// wgpu: Vulkan, Metal or DX12 on a GPU, or Mesa's llvmpipe on a CPU.
    Wgpu,
    /// CUDA through burn's CubeCL backend (only in builds with the `cuda` feature).
    Cuda,
}

impl BackendKind {
    /// Every backend, in the order the help text lists them.
    pub const ALL: [BackendKind; 4] = [BackendKind::Flex, BackendKind::Ndarray, BackendKind::Wgpu, BackendKind::Cuda];

    /// The backend's name in device names.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Flex => "flex",
            BackendKind::Ndarray => "ndarray",
            BackendKind::Wgpu => "wgpu",
            BackendKind::Cuda => "cuda",
        }
    }

    /// Whether the backend runs pccn's host (CPU) kernels: flex and ndarray.
    pub fn is_host(self) -> bool {
        matches!(self, BackendKind::Flex | BackendKind::Ndarray)
    }

    /// Whether the backend has several devices to choose from by index.
    fn indexed(self) -> bool {
        matches!(self, BackendKind::Wgpu | BackendKind::Cuda)
    }
}

/// A device: a backend and, for the GPU backends, which device of the machine (`None`: the
/// backend's own choice, the first CUDA device or the adapter wgpu prefers).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct DeviceChoice {
    /// The backend.
    pub backend: BackendKind,
    /// `N` in `wgpu:N` or `cuda:N`.
    pub index: Option<usize>,
}

impl DeviceChoice {
    /// flex, burn's CPU backend.
    pub const FLEX: DeviceChoice = DeviceChoice { backend: BackendKind::Flex, index: None };
    /// ndarray, the other CPU backend.
    pub const NDARRAY: DeviceChoice = DeviceChoice { backend: BackendKind::Ndarray, index: None };
    /// wgpu on the adapter it prefers.
    pub const WGPU: DeviceChoice = DeviceChoice { backend: BackendKind::Wgpu, index: None };
    /// The first CUDA device.
    pub const CUDA: DeviceChoice = DeviceChoice { backend: BackendKind::Cuda, index: None };
    /// The device names as the help text and error messages list them.
    pub const NAMES: [&'static str; 6] = ["flex", "ndarray", "wgpu", "wgpu:N", "cuda", "cuda:N"];
    /// One device of every backend that builds without downloads (the devices tests run on).
    pub const ALL: [DeviceChoice; 3] = [DeviceChoice::FLEX, DeviceChoice::NDARRAY, DeviceChoice::WGPU];

    /// The burn device for inference (no gradient tracking), or why this machine or build has
    /// no such device: a CUDA device in a build without the `cuda` feature, no NVIDIA driver,
    /// an index past the devices found, no wgpu adapter at all.
    pub fn try_device(self) -> Result<Device, PccnError> {
        let unavailable = |reason: String| PccnError::DeviceUnavailable { device: self.to_string(), reason };
        match (self.backend, self.index) {
            (BackendKind::Flex, _) => Ok(Device::flex()),
            #[allow(deprecated)]
            (BackendKind::Ndarray, _) => Ok(Device::ndarray()),
            (BackendKind::Wgpu, index) => {
                let adapters = Device::enumerate(DeviceType::Wgpu).into_vec();
                if adapters.is_empty() {
                    return Err(unavailable(
                        "wgpu finds no adapter: no Vulkan, Metal or DX12 driver (without a GPU on Linux, Mesa's \
                         CPU driver serves: apt-get install mesa-vulkan-drivers)"
                            .into(),
                    ));
                }
                match index {
                    None => Ok(Device::wgpu(DeviceKind::DefaultDevice)),
                    Some(i) => {
                        let found = adapters.len();
                        adapters
                            .into_iter()
                            .nth(i)
                            .ok_or_else(|| unavailable(format!("there is no device {i}: wgpu finds {found} (they count from 0)")))
                    }
                }
            }
            (BackendKind::Cuda, index) => cuda_device(index.unwrap_or(0)).map_err(unavailable),
        }
    }

    /// The burn device for inference; panics where [`DeviceChoice::try_device`] errs (entry
    /// points ask that first).
    pub fn device(self) -> Device {
        self.try_device().unwrap_or_else(|e| panic!("{e}"))
    }

    /// The same device with autodiff enabled, for training and gradient checks.
    pub fn autodiff_device(self) -> Device {
        self.device().autodiff()
    }

    /// [`DeviceChoice::try_device`] with autodiff enabled.
    pub fn try_autodiff_device(self) -> Result<Device, PccnError> {
        self.try_device().map(Device::autodiff)
    }
}

#[cfg(feature = "cuda")]
fn cuda_device(index: usize) -> Result<Device, String> {
    // Asking for the devices loads the driver if it is there; without it the list is empty.
    let found = Device::enumerate(DeviceType::Cuda).len();
    match found {
        0 => Err("no CUDA device: the NVIDIA driver (libcuda.so) is not installed or sees no GPU".into()),
        n if index >= n => Err(format!("there is no device {index}: the CUDA driver sees {n} (they count from 0)")),
        _ => Ok(Device::cuda(index)),
    }
}

#[cfg(not(feature = "cuda"))]
fn cuda_device(_index: usize) -> Result<Device, String> {
    Err("this build of pccn has no CUDA backend: build it with `cargo build --features cuda` \
         (burn 0.22.1's CUDA backend downloads CubeCL's LLVM from github.com while it builds)"
        .into())
}

impl fmt::Display for DeviceChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.index {
            None => f.write_str(self.backend.name()),
            Some(i) => write!(f, "{}:{i}", self.backend.name()),
        }
    }
}

impl FromStr for DeviceChoice {
    type Err = PccnError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let unknown = || PccnError::UnknownDevice { name: s.to_string(), expected: DeviceChoice::NAMES.join(", ") };
        let (name, index) = match s.split_once(':') {
            Some((name, index)) => (name, Some(index.parse::<usize>().map_err(|_| unknown())?)),
            None => (s, None),
        };
        let backend = BackendKind::ALL.into_iter().find(|b| b.name() == name).ok_or_else(unknown)?;
        if index.is_some() && !backend.indexed() {
            return Err(PccnError::UnknownDevice {
                name: format!("{s}` (`{name}` has one device: write `{name}`"),
                expected: DeviceChoice::NAMES.join(", "),
            });
        }
        Ok(DeviceChoice { backend, index })
    }
}

/// In RON a device is a bare name (`device: flex`) or, with an index, a string
/// (`device: "wgpu:1"`).
impl Serialize for DeviceChoice {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self.index {
            None => serializer.serialize_unit_variant("DeviceChoice", 0, self.backend.name()),
            Some(_) => serializer.serialize_str(&self.to_string()),
        }
    }
}

impl<'de> Deserialize<'de> for DeviceChoice {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        // Untagged content reads a bare identifier (`flex`) as its name, like a string.
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Written {
            Name(String),
        }
        let Written::Name(name) = Written::deserialize(deserializer)
            .map_err(|_| serde::de::Error::custom(format!("expected a device name: one of {}", DeviceChoice::NAMES.join(", "))))?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_on_the_command_line_and_in_ron() {
        for text in ["flex", "ndarray", "wgpu", "wgpu:1", "cuda", "cuda:3"] {
            let device: DeviceChoice = text.parse().unwrap();
            assert_eq!(device.to_string(), text);
            let ron_text = ron::to_string(&device).unwrap();
            assert_eq!(ron::from_str::<DeviceChoice>(&ron_text).unwrap(), device, "{ron_text}");
        }
        assert_eq!(ron::to_string(&DeviceChoice::FLEX).unwrap(), "flex", "a bare name, as the configs write it");
        assert_eq!(ron::from_str::<DeviceChoice>("\"wgpu:2\"").unwrap(), DeviceChoice { backend: BackendKind::Wgpu, index: Some(2) });
    }

    #[test]
    fn unknown_names_list_the_known_ones() {
        let err = "cuda9".parse::<DeviceChoice>().unwrap_err().to_string();
        assert!(err.contains("cuda9") && err.contains("flex, ndarray, wgpu, wgpu:N, cuda, cuda:N"), "{err}");
        for bad in ["wgpu:x", "wgpu:-1", "tpu:0", ""] {
            assert!(bad.parse::<DeviceChoice>().is_err(), "{bad}");
        }
        let err = "flex:1".parse::<DeviceChoice>().unwrap_err().to_string();
        assert!(err.contains("`flex` has one device"), "{err}");
        let err = ron::from_str::<DeviceChoice>("tpu").unwrap_err().to_string();
        assert!(err.contains("unknown device `tpu`"), "{err}");
    }

    #[test]
    fn cuda_without_its_backend_or_driver_is_an_error_saying_what_is_missing() {
        match DeviceChoice::CUDA.try_device() {
            // Only a build with the backend, on a machine with an NVIDIA driver and a GPU.
            Ok(_) => {
                let built_with_cuda = cfg!(feature = "cuda");
                assert!(built_with_cuda, "only the cuda feature opens a CUDA device");
            }
            Err(e) => {
                let err = e.to_string();
                assert!(err.starts_with("device cuda is not available: "), "{err}");
                if cfg!(feature = "cuda") {
                    assert!(err.contains("driver"), "{err}");
                } else {
                    assert!(err.contains("--features cuda"), "{err}");
                }
            }
        }
        let err = "cuda:7".parse::<DeviceChoice>().unwrap().try_device().unwrap_err().to_string();
        assert!(err.starts_with("device cuda:7 is not available: "), "{err}");
    }

    #[test]
    fn cpu_devices_open_without_asking_any_driver() {
        assert!(DeviceChoice::FLEX.try_device().is_ok());
        assert!(DeviceChoice::NDARRAY.try_device().is_ok());
    }
}
