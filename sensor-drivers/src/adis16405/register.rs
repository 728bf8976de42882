//! ADIS16400/16405 register map (datasheet Rev. B, Table 8). Each address is the lower
//! byte of a 16-bit register; writes go one byte at a time, low byte at the address,
//! high byte at address + 1.

/// Flash memory write count.
pub const FLASH_CNT: u8 = 0x00;
/// Power supply measurement, 14-bit unsigned, 2.418 mV/LSB.
pub const SUPPLY_OUT: u8 = 0x02;
/// X-axis gyroscope output, 14-bit two's complement.
pub const XGYRO_OUT: u8 = 0x04;
/// Y-axis gyroscope output.
pub const YGYRO_OUT: u8 = 0x06;
/// Z-axis gyroscope output.
pub const ZGYRO_OUT: u8 = 0x08;
/// X-axis accelerometer output, 14-bit two's complement, 3.333 mg/LSB.
pub const XACCL_OUT: u8 = 0x0A;
/// Y-axis accelerometer output.
pub const YACCL_OUT: u8 = 0x0C;
/// Z-axis accelerometer output.
pub const ZACCL_OUT: u8 = 0x0E;
/// X-axis magnetometer output, 14-bit two's complement, 0.5 mgauss/LSB.
pub const XMAGN_OUT: u8 = 0x10;
/// Y-axis magnetometer output.
pub const YMAGN_OUT: u8 = 0x12;
/// Z-axis magnetometer output.
pub const ZMAGN_OUT: u8 = 0x14;
/// Temperature output, 12-bit two's complement, 0.14 °C/LSB, 0 = 25 °C.
pub const TEMP_OUT: u8 = 0x16;
/// Auxiliary ADC output, 12-bit unsigned, 805.8 µV/LSB.
pub const AUX_ADC: u8 = 0x18;
/// X-axis gyroscope bias offset.
pub const XGYRO_OFF: u8 = 0x1A;
/// Y-axis gyroscope bias offset.
pub const YGYRO_OFF: u8 = 0x1C;
/// Z-axis gyroscope bias offset.
pub const ZGYRO_OFF: u8 = 0x1E;
/// X-axis accelerometer bias offset.
pub const XACCL_OFF: u8 = 0x20;
/// Y-axis accelerometer bias offset.
pub const YACCL_OFF: u8 = 0x22;
/// Z-axis accelerometer bias offset.
pub const ZACCL_OFF: u8 = 0x24;
/// X-axis magnetometer hard-iron correction.
pub const XMAGN_HIF: u8 = 0x26;
/// Y-axis magnetometer hard-iron correction.
pub const YMAGN_HIF: u8 = 0x28;
/// Z-axis magnetometer hard-iron correction.
pub const ZMAGN_HIF: u8 = 0x2A;
/// X-axis magnetometer soft-iron correction (default 0x0800).
pub const XMAGN_SIF: u8 = 0x2C;
/// Y-axis magnetometer soft-iron correction.
pub const YMAGN_SIF: u8 = 0x2E;
/// Z-axis magnetometer soft-iron correction.
pub const ZMAGN_SIF: u8 = 0x30;
/// Auxiliary digital I/O control.
pub const GPIO_CTRL: u8 = 0x32;
/// Miscellaneous control: self-test, data-ready.
pub const MSC_CTRL: u8 = 0x34;
/// Internal sample period.
pub const SMPL_PRD: u8 = 0x36;
/// Digital filter taps and gyro dynamic range.
pub const SENS_AVG: u8 = 0x38;
/// Sleep / power-down.
pub const SLP_CNT: u8 = 0x3A;
/// Diagnostic status.
pub const DIAG_STAT: u8 = 0x3C;
/// Global commands.
pub const GLOB_CMD: u8 = 0x3E;
/// Alarm 1 amplitude threshold.
pub const ALM_MAG1: u8 = 0x40;
/// Alarm 2 amplitude threshold.
pub const ALM_MAG2: u8 = 0x42;
/// Alarm 1 sample size.
pub const ALM_SMPL1: u8 = 0x44;
/// Alarm 2 sample size.
pub const ALM_SMPL2: u8 = 0x46;
/// Alarm control.
pub const ALM_CTRL: u8 = 0x48;
/// Auxiliary DAC data.
pub const AUX_DAC: u8 = 0x4A;
/// Product identifier; reads 16405 (0x4015).
pub const PROD_ID: u8 = 0x56;

/// The ADIS16405's product ID.
pub const PRODUCT_ID_16405: u16 = 0x4015;
/// First byte of the burst-read command 0x3E00.
pub const BURST_CMD: u8 = 0x3E;
/// Words a burst read returns: SUPPLY_OUT … AUX_ADC.
pub const BURST_WORDS: usize = 12;

/// MSC_CTRL bits.
pub mod msc {
    /// Memory test.
    pub const MEMORY_TEST: u16 = 1 << 11;
    /// Internal self-test (clears itself when done).
    pub const INTERNAL_SELF_TEST: u16 = 1 << 10;
    /// Manual self-test, negative stimulus.
    pub const MANUAL_SELF_TEST_NEG: u16 = 1 << 9;
    /// Manual self-test, positive stimulus.
    pub const MANUAL_SELF_TEST_POS: u16 = 1 << 8;
    /// Data-ready enable.
    pub const DATA_READY_ENABLE: u16 = 1 << 2;
    /// Data-ready polarity: 1 = active high.
    pub const DATA_READY_ACTIVE_HIGH: u16 = 1 << 1;
    /// Data-ready line: 1 = DIO2, 0 = DIO1.
    pub const DATA_READY_DIO2: u16 = 1 << 0;
}

/// GLOB_CMD bits.
pub mod glob {
    /// Software reset.
    pub const SOFTWARE_RESET: u16 = 1 << 7;
    /// Precision autonull.
    pub const PRECISION_AUTONULL: u16 = 1 << 4;
    /// Flash update.
    pub const FLASH_UPDATE: u16 = 1 << 3;
    /// Auxiliary DAC data latch.
    pub const DAC_LATCH: u16 = 1 << 2;
    /// Factory calibration restore.
    pub const FACTORY_RESTORE: u16 = 1 << 1;
    /// Autonull.
    pub const AUTONULL: u16 = 1 << 0;
}
