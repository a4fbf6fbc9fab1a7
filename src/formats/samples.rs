//! What a file's voxels are: the element types and byte orders the
//! readers know, the values as stored ([`Samples`], one vector per type),
//! and the one primitive every reader reduces to, decoding a block of
//! bytes ([`decode`]; [`encode`] is its inverse for the writers). A new
//! element type is added here, not in the readers.

/// Element type of the voxels in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScalarType {
    /// Unsigned 8-bit integer (MetaImage `MET_UCHAR`).
    U8,
    /// Signed 8-bit integer (MetaImage `MET_CHAR`).
    I8,
    /// Unsigned 16-bit integer (MetaImage `MET_USHORT`).
    U16,
    /// Signed 16-bit integer (MetaImage `MET_SHORT`), e.g. CT in HU.
    I16,
    /// IEEE 754 single precision (MetaImage `MET_FLOAT`).
    F32,
    /// Signed 32-bit integer (MetaImage `MET_INT`), e.g. dose or label maps.
    I32,
    /// Unsigned 32-bit integer (MetaImage `MET_UINT`).
    U32,
    /// IEEE 754 double precision (MetaImage `MET_DOUBLE`), e.g. simulations.
    F64,
}

impl ScalarType {
    /// Every type, for tests and messages.
    pub const ALL: [ScalarType; 8] = [
        ScalarType::U8,
        ScalarType::I8,
        ScalarType::U16,
        ScalarType::I16,
        ScalarType::F32,
        ScalarType::I32,
        ScalarType::U32,
        ScalarType::F64,
    ];

    /// Bytes per voxel in the file.
    pub fn size_bytes(self) -> u64 {
        match self {
            ScalarType::U8 | ScalarType::I8 => 1,
            ScalarType::U16 | ScalarType::I16 => 2,
            ScalarType::F32 | ScalarType::I32 | ScalarType::U32 => 4,
            ScalarType::F64 => 8,
        }
    }

    /// Precision of the renderer's volume when this type is converted
    /// through a window with no `bits` given: 8 for the 8-bit types, 16
    /// otherwise (see [`FileVolume::to_volume`]).
    pub fn bits(self) -> u8 {
        match self {
            ScalarType::U8 | ScalarType::I8 => 8,
            _ => 16,
        }
    }

    /// The unsigned type that stores a volume of `bits` precision without loss.
    pub fn for_bits(bits: u8) -> Option<ScalarType> {
        match bits {
            8 => Some(ScalarType::U8),
            16 => Some(ScalarType::U16),
            _ => None,
        }
    }

    /// Lower-case name as scene files spell it (`u8`, `i16`, `f32`...).
    pub fn name(self) -> &'static str {
        match self {
            ScalarType::U8 => "u8",
            ScalarType::I8 => "i8",
            ScalarType::U16 => "u16",
            ScalarType::I16 => "i16",
            ScalarType::F32 => "f32",
            ScalarType::I32 => "i32",
            ScalarType::U32 => "u32",
            ScalarType::F64 => "f64",
        }
    }

    /// True for the floating-point types (whose values may be NaN).
    pub fn is_float(self) -> bool {
        matches!(self, ScalarType::F32 | ScalarType::F64)
    }
}

/// Byte order of multi-byte voxels in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Endian {
    /// Least significant byte first.
    Little,
    /// Most significant byte first.
    Big,
}

/// Voxel values exactly as a file stores them, one vector per element type.
#[derive(Clone, Debug, PartialEq)]
pub enum Samples {
    U8(Vec<u8>),
    I8(Vec<i8>),
    U16(Vec<u16>),
    I16(Vec<i16>),
    F32(Vec<f32>),
    I32(Vec<i32>),
    U32(Vec<u32>),
    F64(Vec<f64>),
}

impl Samples {
    /// The element type.
    pub fn scalar(&self) -> ScalarType {
        match self {
            Samples::U8(_) => ScalarType::U8,
            Samples::I8(_) => ScalarType::I8,
            Samples::U16(_) => ScalarType::U16,
            Samples::I16(_) => ScalarType::I16,
            Samples::F32(_) => ScalarType::F32,
            Samples::I32(_) => ScalarType::I32,
            Samples::U32(_) => ScalarType::U32,
            Samples::F64(_) => ScalarType::F64,
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Samples::U8(v) => v.len(),
            Samples::I8(v) => v.len(),
            Samples::U16(v) => v.len(),
            Samples::I16(v) => v.len(),
            Samples::F32(v) => v.len(),
            Samples::I32(v) => v.len(),
            Samples::U32(v) => v.len(),
            Samples::F64(v) => v.len(),
        }
    }

    /// True when there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends `other`'s values; false (and nothing appended) where its
    /// element type differs.
    pub fn append(&mut self, other: Samples) -> bool {
        macro_rules! cat {
            ($($t:ident),*) => {
                match (self, other) {
                    $((Samples::$t(a), Samples::$t(b)) => {
                        a.extend(b);
                        true
                    })*
                    _ => false,
                }
            };
        }
        cat!(U8, I8, U16, I16, F32, I32, U32, F64)
    }

    /// Value `i` as `f64` (exact for every type).
    pub fn get(&self, i: usize) -> f64 {
        match self {
            Samples::U8(v) => f64::from(v[i]),
            Samples::I8(v) => f64::from(v[i]),
            Samples::U16(v) => f64::from(v[i]),
            Samples::I16(v) => f64::from(v[i]),
            Samples::F32(v) => f64::from(v[i]),
            Samples::I32(v) => f64::from(v[i]),
            Samples::U32(v) => f64::from(v[i]),
            Samples::F64(v) => v[i],
        }
    }
}

/// Decodes `bytes` (whose length must be a multiple of the element size)
/// into values of type `scalar`.
pub fn decode(bytes: &[u8], scalar: ScalarType, endian: Endian) -> Samples {
    fn words<const N: usize, T>(
        bytes: &[u8],
        endian: Endian,
        le: fn([u8; N]) -> T,
        be: fn([u8; N]) -> T,
    ) -> Vec<T> {
        bytes
            .chunks_exact(N)
            .map(|c| {
                let mut a = [0u8; N];
                a.copy_from_slice(c);
                match endian {
                    Endian::Little => le(a),
                    Endian::Big => be(a),
                }
            })
            .collect()
    }
    match scalar {
        ScalarType::U8 => Samples::U8(bytes.to_vec()),
        ScalarType::I8 => Samples::I8(bytes.iter().map(|&b| b as i8).collect()),
        ScalarType::U16 => {
            Samples::U16(words(bytes, endian, u16::from_le_bytes, u16::from_be_bytes))
        }
        ScalarType::I16 => {
            Samples::I16(words(bytes, endian, i16::from_le_bytes, i16::from_be_bytes))
        }
        ScalarType::F32 => {
            Samples::F32(words(bytes, endian, f32::from_le_bytes, f32::from_be_bytes))
        }
        ScalarType::I32 => {
            Samples::I32(words(bytes, endian, i32::from_le_bytes, i32::from_be_bytes))
        }
        ScalarType::U32 => {
            Samples::U32(words(bytes, endian, u32::from_le_bytes, u32::from_be_bytes))
        }
        ScalarType::F64 => {
            Samples::F64(words(bytes, endian, f64::from_le_bytes, f64::from_be_bytes))
        }
    }
}

/// Encodes `samples` with the given byte order (the inverse of [`decode`]).
pub fn encode(samples: &Samples, endian: Endian) -> Vec<u8> {
    fn put<const N: usize, T: Copy>(
        v: &[T],
        endian: Endian,
        le: fn(T) -> [u8; N],
        be: fn(T) -> [u8; N],
    ) -> Vec<u8> {
        v.iter()
            .flat_map(|&x| match endian {
                Endian::Little => le(x),
                Endian::Big => be(x),
            })
            .collect()
    }
    match samples {
        Samples::U8(v) => v.clone(),
        Samples::I8(v) => v.iter().map(|&x| x as u8).collect(),
        Samples::U16(v) => put(v, endian, u16::to_le_bytes, u16::to_be_bytes),
        Samples::I16(v) => put(v, endian, i16::to_le_bytes, i16::to_be_bytes),
        Samples::F32(v) => put(v, endian, f32::to_le_bytes, f32::to_be_bytes),
        Samples::I32(v) => put(v, endian, i32::to_le_bytes, i32::to_be_bytes),
        Samples::U32(v) => put(v, endian, u32::to_le_bytes, u32::to_be_bytes),
        Samples::F64(v) => put(v, endian, f64::to_le_bytes, f64::to_be_bytes),
    }
}
