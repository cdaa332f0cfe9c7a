// The file form with a file that does not exist.
tgx_macros::tgraph_file!("no/such/model.tgx");
