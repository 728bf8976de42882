//! Files a run leaves behind and reads back: run folders, plots, CCSDS attitude
//! ephemeris messages, the run's CSV files.

pub mod aem;
pub mod folder;
pub mod output;
pub mod plots;
