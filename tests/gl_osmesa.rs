//! GL contexts on OSMesa: renderers on one thread keep to their own context.

mod common;

#[test]
fn two_osmesa_renderers_on_one_thread_draw_into_their_own_contexts() {
    common::two_renderers_on_one_thread(simrun::mj::GlRequest::OsMesa);
}
