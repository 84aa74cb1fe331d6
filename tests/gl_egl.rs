//! GL contexts on EGL: renderers on one thread keep to their own context. (EGL and OSMesa
//! cannot share a process under MuJoCo 2.2, so OSMesa has its own test binary, gl_osmesa.rs.)

use crate::common;

#[test]
fn two_egl_renderers_on_one_thread_draw_into_their_own_contexts() {
    common::two_renderers_on_one_thread(simrun::mj::GlRequest::Egl);
}

/// Draws job `k`: the UR5e in a pose of its own.
fn draw<'m>(
    r: &mut simrun::mj::Renderer<'m>,
    data: &mut simrun::mj::Data<'m>,
    k: usize,
) -> Result<(usize, Vec<u8>), simrun::Error> {
    for (i, q) in data.qpos_mut().iter_mut().enumerate() {
        *q = 0.3 * (k as f64 + i as f64).sin();
    }
    data.kinematics_for_render();
    let mut rgb = Vec::new();
    r.render(data, &mut rgb)?;
    Ok((k, rgb))
}

/// Frames drawn on three contexts (three threads, EGL displays of their own) come back in
/// order and byte for byte the frames one context draws; a failing frame stops the drawing
/// with its error, and nothing after it is handed on.
#[test]
fn frames_drawn_on_several_contexts_come_back_in_order_and_identical() {
    use simrun::mj::{Camera, GlRequest, Model, Renderer};
    use simrun::render::Contexts;
    let mut model = Model::from_xml_string(simrun::arm::BUILTIN_MODEL, "ur5e.xml").unwrap();
    model.ensure_offscreen_size(160, 120);
    let camera = Camera::ModelDefault;
    let jobs = 12;
    let drawn_on = |threads: usize| {
        let mut first = Renderer::new(&model, GlRequest::Egl, 160, 120, &camera).unwrap();
        let mut got = Vec::new();
        let contexts = Contexts {
            first: &mut first,
            camera: &camera,
            threads,
        };
        let drawing = contexts
            .draw_in_order(jobs, &simrun::Stop::never(), draw, |k, frame| {
                got.push((k, frame));
                true
            })
            .unwrap();
        assert_eq!(drawing.delivered, jobs);
        got
    };
    let one = drawn_on(1);
    let three = drawn_on(3);
    for (k, ((k1, (j1, a)), (k3, (j3, b)))) in one.iter().zip(&three).enumerate() {
        assert_eq!((*k1, *j1, *k3, *j3), (k, k, k, k), "out of order");
        assert!(a == b, "frame {k} differs between one and three contexts");
    }
    assert_ne!(one[0].1 .1, one[5].1 .1, "the frames show different poses");

    let mut first = Renderer::new(&model, GlRequest::Egl, 160, 120, &camera).unwrap();
    let mut handed_on = Vec::new();
    let contexts = Contexts {
        first: &mut first,
        camera: &camera,
        threads: 2,
    };
    let failed = contexts.draw_in_order(
        jobs,
        &simrun::Stop::never(),
        |r, data, k| match k {
            4 => Err(simrun::Error::Output("frame 4 failed".into())),
            _ => draw(r, data, k).map(|(k, _)| k),
        },
        |k, _| {
            handed_on.push(k);
            true
        },
    );
    assert!(
        matches!(&failed, Err(e) if e.to_string().contains("frame 4 failed")),
        "{failed:?}"
    );
    assert!(
        handed_on.iter().all(|&k| k < 4) && handed_on.windows(2).all(|w| w[1] == w[0] + 1),
        "handed on after the failure or out of order: {handed_on:?}"
    );
}
