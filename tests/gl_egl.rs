//! GL contexts on EGL: renderers on one thread keep to their own context. (EGL and OSMesa
//! cannot share a process under MuJoCo 2.2, so OSMesa has its own test binary, gl_osmesa.rs.)

mod common;

#[test]
fn two_egl_renderers_on_one_thread_draw_into_their_own_contexts() {
    common::two_renderers_on_one_thread(simrun::mj::GlRequest::Egl);
}
