//! Units, modes and decoded outputs of the ADIS16405.

/// Standard gravity, m/s² (CGPM 1901), for the accelerometer's mg/LSB.
pub const STANDARD_GRAVITY: f32 = 9.806_65;
/// One gauss in tesla.
pub const GAUSS: f32 = 1e-4;

/// Gyro dynamic range (SENS_AVG bits 10:8). The bit patterns are from the datasheet
/// table as read here and are marked *uncertain*; the scale factor follows the range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum GyroRange {
    /// ±75 °/s, 0.0125 °/s per LSB (bits 10:8 = 001).
    Dps75,
    /// ±150 °/s, 0.025 °/s per LSB (010).
    Dps150,
    /// ±300 °/s, 0.05 °/s per LSB (100, the default).
    Dps300,
}

impl GyroRange {
    /// Scale factor, °/s per LSB (datasheet).
    #[must_use]
    pub fn deg_per_s_per_lsb(self) -> f32 {
        match self {
            GyroRange::Dps75 => 0.0125,
            GyroRange::Dps150 => 0.025,
            GyroRange::Dps300 => 0.05,
        }
    }

    /// Scale factor converted once to rad/s per LSB.
    #[must_use]
    pub fn rad_per_s_per_lsb(self) -> f32 {
        self.deg_per_s_per_lsb() * (core::f32::consts::PI / 180.0)
    }

    /// SENS_AVG bits 10:8.
    #[must_use]
    pub fn bits(self) -> u16 {
        match self {
            GyroRange::Dps75 => 0b001 << 8,
            GyroRange::Dps150 => 0b010 << 8,
            GyroRange::Dps300 => 0b100 << 8,
        }
    }

    /// The range a SENS_AVG value selects, if its bits 10:8 are one of the three.
    #[must_use]
    pub fn from_bits(sens_avg: u16) -> Option<GyroRange> {
        match (sens_avg >> 8) & 0b111 {
            0b001 => Some(GyroRange::Dps75),
            0b010 => Some(GyroRange::Dps150),
            0b100 => Some(GyroRange::Dps300),
            _ => None,
        }
    }

    /// Fewest filter taps (as log₂, SENS_AVG bits 2:0) the range needs. The datasheet
    /// ties the narrow ranges to a minimum filter length; these values are *uncertain*
    /// and only checked, never written by the driver on its own.
    #[must_use]
    pub fn min_taps_log2(self) -> u8 {
        match self {
            GyroRange::Dps75 => 4,
            GyroRange::Dps150 => 2,
            GyroRange::Dps300 => 0,
        }
    }
}

/// SMPL_PRD time base (bit 7).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TimeBase {
    /// 0.61035 ms.
    Short,
    /// 18.921 ms.
    Long,
}

/// Data-ready output line (MSC_CTRL bit 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum DataReadyPin {
    /// DIO1.
    Dio1,
    /// DIO2.
    Dio2,
}

/// DIAG_STAT decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DiagStat(pub u16);

impl DiagStat {
    /// Bits 15/14/13: Z/Y/X accelerometer self-test failures.
    pub const ACCEL_SELF_TEST: u16 = 0b111 << 13;
    /// Bits 12/11/10: X/Y/Z gyro self-test failures.
    pub const GYRO_SELF_TEST: u16 = 0b111 << 10;
    /// Bit 9: alarm 2.
    pub const ALARM2: u16 = 1 << 9;
    /// Bit 8: alarm 1.
    pub const ALARM1: u16 = 1 << 8;
    /// Bit 6: flash checksum error.
    pub const FLASH_CHECKSUM: u16 = 1 << 6;
    /// Bit 5: self-test error.
    pub const SELF_TEST: u16 = 1 << 5;
    /// Bit 4: sensor over-range.
    pub const OVER_RANGE: u16 = 1 << 4;
    /// Bit 3: SPI communication failure.
    pub const SPI_FAILURE: u16 = 1 << 3;
    /// Bit 2: flash update failed.
    pub const FLASH_UPDATE: u16 = 1 << 2;
    /// Bit 1: supply above 5.25 V.
    pub const SUPPLY_HIGH: u16 = 1 << 1;
    /// Bit 0: supply below 4.75 V.
    pub const SUPPLY_LOW: u16 = 1 << 0;
    /// The bits a self-test result is read from (5 and 15:10).
    pub const SELF_TEST_RESULT: u16 =
        Self::SELF_TEST | Self::ACCEL_SELF_TEST | Self::GYRO_SELF_TEST;

    /// Any bit set.
    #[must_use]
    pub fn any(self) -> bool {
        self.0 != 0
    }

    /// Over-range flag.
    #[must_use]
    pub fn over_range(self) -> bool {
        self.0 & Self::OVER_RANGE != 0
    }

    /// Gyro self-test failure on X, Y, Z.
    #[must_use]
    pub fn gyro_self_test_failed(self) -> [bool; 3] {
        [
            self.0 & (1 << 12) != 0,
            self.0 & (1 << 11) != 0,
            self.0 & (1 << 10) != 0,
        ]
    }

    /// Accelerometer self-test failure on X, Y, Z.
    #[must_use]
    pub fn accel_self_test_failed(self) -> [bool; 3] {
        [
            self.0 & (1 << 13) != 0,
            self.0 & (1 << 14) != 0,
            self.0 & (1 << 15) != 0,
        ]
    }
}

/// One burst read, decoded to SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Sample {
    /// Angular rate, sensor axes, rad/s (after the optional calibration).
    pub gyro_rad_s: [f32; 3],
    /// Specific force, sensor axes, m/s².
    pub accel_m_s2: [f32; 3],
    /// Magnetic field, sensor axes, T (after the optional calibration).
    pub mag_t: [f32; 3],
    /// Internal temperature, °C.
    pub temperature_c: f32,
    /// Supply voltage, V.
    pub supply_v: f32,
    /// Auxiliary ADC, V.
    pub aux_adc_v: f32,
    /// ND: every output word had its new-data bit set.
    pub new_data: bool,
    /// DIAG_STAT, read because an output word had its EA (error/alarm) bit set; `None`
    /// when no EA bit was set.
    pub diag: Option<DiagStat>,
}

/// The twelve raw burst words.
pub type BurstWords = [u16; super::register::BURST_WORDS];

/// Sign-extend the low `bits` bits of `word` (two's complement).
#[must_use]
pub fn sign_extend(word: u16, bits: u32) -> i16 {
    let shift = 16 - bits;
    ((word << shift) as i16) >> shift
}

/// The low `bits` bits of `word`, unsigned.
#[must_use]
pub fn unsigned(word: u16, bits: u32) -> u16 {
    word & ((1u16 << bits) - 1)
}

/// ND (bit 15) of an output word.
pub const ND: u16 = 1 << 15;
/// EA (bit 14) of an output word.
pub const EA: u16 = 1 << 14;

/// A 3×3 scale/misalignment matrix and bias applied after decoding:
/// `out = M (raw − bias)`. Identity and zero by default.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Calibration {
    /// Row-major correction matrix.
    pub matrix: [[f32; 3]; 3],
    /// Bias, in the output's SI unit.
    pub bias: [f32; 3],
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration {
            matrix: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            bias: [0.0; 3],
        }
    }
}

impl Calibration {
    /// `M (raw − bias)`.
    #[must_use]
    pub fn apply(&self, raw: [f32; 3]) -> [f32; 3] {
        let d = [
            raw[0] - self.bias[0],
            raw[1] - self.bias[1],
            raw[2] - self.bias[2],
        ];
        let m = &self.matrix;
        [
            m[0][0] * d[0] + m[0][1] * d[1] + m[0][2] * d[2],
            m[1][0] * d[0] + m[1][1] * d[1] + m[1][2] * d[2],
            m[2][0] * d[0] + m[2][1] * d[1] + m[2][2] * d[2],
        ]
    }
}

/// Decode burst words with the gyro `range`, before calibration and without DIAG_STAT.
#[must_use]
pub fn decode_burst(w: &BurstWords, range: GyroRange) -> Sample {
    let gyro = range.rad_per_s_per_lsb();
    let accel = 3.333e-3 * STANDARD_GRAVITY; // 3.333 mg/LSB
    let mag = 0.5e-3 * GAUSS; // 0.5 mgauss/LSB
    let s14 = |i: usize| f32::from(sign_extend(w[i], 14));
    Sample {
        supply_v: f32::from(unsigned(w[0], 14)) * 2.418e-3,
        gyro_rad_s: [s14(1) * gyro, s14(2) * gyro, s14(3) * gyro],
        accel_m_s2: [s14(4) * accel, s14(5) * accel, s14(6) * accel],
        mag_t: [s14(7) * mag, s14(8) * mag, s14(9) * mag],
        temperature_c: 25.0 + f32::from(sign_extend(w[10], 12)) * 0.14,
        aux_adc_v: f32::from(unsigned(w[11], 12)) * 805.8e-6,
        new_data: w.iter().all(|x| x & ND != 0),
        diag: None,
    }
}
