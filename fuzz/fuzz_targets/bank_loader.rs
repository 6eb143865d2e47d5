//! Fuzzes the retrieval-bank loader: any bytes give a bank or a typed
//! error, never a panic; a loaded bank answers a query and hands out every
//! sample's tokens.
#![no_main]

use libfuzzer_sys::fuzz_target;
use procgen3d_core::retrieval::{words_for, Bank};

fuzz_target!(|data: &[u8]| {
    if let Ok(bank) = Bank::parse(data, None) {
        let query = vec![0x5555_5555_5555_5555u64; words_for(bank.side())];
        if let Some(m) = bank.nearest(&query, Some(0)) {
            assert!(m.index < bank.len() && (0.0..=1.0).contains(&m.iou));
        }
        let mut tokens = vec![0; 4096];
        for i in 0..bank.len().min(64) {
            let _ = bank.copy_tokens(i, &mut tokens);
        }
    }
});
