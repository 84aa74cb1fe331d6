//! A contact sheet: small animations of many sweep cells tiled into one labelled GIF, so a
//! whole sweep can be watched at once.

use std::path::Path;

use plotters::prelude::*;

use crate::mj::{Data, GlRequest, Model, Renderer};
use crate::output::gif::{schedule, GifWriter};
use crate::render::Contexts;
use crate::sim::FrameState;
use crate::{Error, Stop};

/// Most cells a sheet holds.
pub(crate) const MAX_CELLS: usize = 64;
/// Tile size (pixels).
pub(crate) const TILE: (u32, u32) = (240, 180);

/// Renders every `(label, run)` as a tile and writes the animated sheet to `path`. All runs
/// must have the same frame rate and length (a sweep's cells differ only in parameters).
pub(crate) fn write_contact_sheet<'m>(
    path: &Path,
    model: &'m Model,
    gl: GlRequest,
    cells: &[(String, Vec<FrameState>)],
    fps: f64,
    threads: usize,
    stop: &Stop,
) -> Result<(), Error> {
    if cells.is_empty() || cells.len() > MAX_CELLS {
        return Err(crate::limits::Invalid::refused(
            "--contact-sheet",
            format!(
                "a contact sheet holds 1 to {MAX_CELLS} cells, not {}",
                cells.len()
            ),
        )
        .into());
    }
    crate::output::plot::ensure_font()?;
    let cols = (cells.len() as f64).sqrt().ceil() as usize;
    let rows = cells.len().div_ceil(cols);
    let (tw, th) = TILE;
    let (w, h) = (tw * cols as u32, th * rows as u32);
    let frames = cells.iter().map(|(_, f)| f.len()).min().unwrap_or(0);
    let camera = crate::render::frame_the_motion(model, &cells[0].1, &Default::default());
    let mut renderer = Renderer::new(model, gl, tw, th, &camera)?;
    let mocap = model.body("goal").and_then(|b| model.mocap_index(b));
    let mut gif = GifWriter::new(path, w, h)?;
    let frames = schedule(frames, fps, frames as f64 / fps);
    // Each sheet frame is one job, drawn whole (every tile, every label) on one context.
    let draw = |renderer: &mut Renderer<'m>, data: &mut Data<'m>, job: usize| {
        let k = frames[job].0;
        let mut tile = Vec::new();
        let mut sheet = vec![0u8; 3 * (w * h) as usize];
        for (i, (label, run)) in cells.iter().enumerate() {
            let f = &run[k];
            data.qpos_mut().copy_from_slice(&f.qpos);
            if let Some(m) = mocap {
                data.set_mocap_pos(m, &f.goal);
            }
            data.kinematics_for_render();
            renderer.render_decorated(
                data,
                &crate::mj::Decorations {
                    goal_markers: f.goal_markers(mocap.is_some()),
                    ..Default::default()
                },
                &mut tile,
            )?;
            let (x0, y0) = ((i % cols) as u32 * tw, (i / cols) as u32 * th);
            for y in 0..th {
                let src = &tile[(3 * y * tw) as usize..(3 * (y + 1) * tw) as usize];
                let dst = (3 * ((y0 + y) * w + x0)) as usize;
                sheet[dst..dst + src.len()].copy_from_slice(src);
            }
            label_tile(&mut sheet, (w, h), (x0, y0), label)
                .map_err(|e| Error::Output(format!("cannot label {}: {e}", path.display())))?;
        }
        Ok(sheet)
    };
    let mut written = Ok(());
    let sink = |job: usize, sheet: Vec<u8>| {
        written = gif.add_frame(&sheet, frames[job].1);
        written.is_ok()
    };
    let contexts = Contexts {
        first: &mut renderer,
        camera: &camera,
        threads,
    };
    let drawing = contexts.draw_in_order(frames.len(), stop, draw, sink)?;
    written?;
    if drawing.interrupted {
        // The unfinished GIF is dropped, which deletes its temporary file.
        return Err(Error::Interrupted(
            "interrupted while drawing the contact sheet".into(),
        ));
    }
    gif.finish()
}

fn label_tile(
    sheet: &mut [u8],
    size: (u32, u32),
    at: (u32, u32),
    label: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::with_buffer(sheet, size).into_drawing_area();
    let (x, y) = (at.0 as i32, at.1 as i32);
    root.draw(&Rectangle::new(
        [(x, y), (x + TILE.0 as i32 - 1, y + 18)],
        RGBColor(0, 0, 0).mix(0.55).filled(),
    ))?;
    crate::output::plot::draw_text(&root, label, (x + 4, y + 3), 13.0, &WHITE)?;
    root.present()?;
    Ok(())
}
