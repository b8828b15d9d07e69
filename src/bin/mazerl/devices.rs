//! `mazerl devices`: the GPU adapters wgpu finds, and what `--backend auto` would pick.

use clap::Args;

use super::{emit, json_text};
use mazerl::kernels::gpu::{list_adapters, no_adapter_message, AdapterSummary};
use mazerl::kernels::{self, DeviceRequest};
use mazerl::Result;

#[derive(Args, Debug)]
pub struct DevicesArgs {
    /// One JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs `mazerl devices`.
pub fn run(a: DevicesArgs) -> Result<()> {
    let json = a.json;
    let adapters = list_adapters();
    // select(Auto) falls back to the CPU on any GPU failure, so this always answers.
    let auto = kernels::select(DeviceRequest::Auto)?;
    if json {
        #[derive(serde::Serialize)]
        struct Out {
            adapters: Vec<AdapterSummary>,
            auto: &'static str,
            auto_device: String,
            reason: String,
        }
        return emit(&json_text(&Out {
            adapters,
            auto: auto.device.kind(),
            auto_device: auto.device.name(),
            reason: auto.reason.clone(),
        })?);
    }
    let mut text = String::new();
    if adapters.is_empty() {
        text.push_str(&format!("no GPU adapters.\n  {}\n", no_adapter_message()));
    }
    for (i, a) in adapters.iter().enumerate() {
        text.push_str(&format!(
            "[{i}] {} ({}, {}{}) {}\n",
            a.name,
            a.backend,
            a.device_type,
            if a.software { ", software: correctness only" } else { "" },
            a.driver
        ));
    }
    text.push_str(&format!("{}\n", auto.reason));
    emit(&text)
}
