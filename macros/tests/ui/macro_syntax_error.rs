// Not a model: the macro's own input is malformed.
tgx_macros::tgraph!(path = "model.tgx");
tgx_macros::tgraph!(file "model.tgx");
