//! End-to-end tests through the `genscan` binary. One test binary (as
//! ripgrep does); each area has its own module, helpers live in `util`.

mod browser;
mod calib;
mod calibrate;
mod damaged;
mod demo;
mod files;
mod fit;
mod graycode;
mod merge;
mod outputs;
mod scan;
mod shadow;
mod shadow_realistic;
mod show;
mod synth;
mod util;
