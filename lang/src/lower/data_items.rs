//! Data: shapes and values of `data` declarations against the data file.

use super::*;

impl<'a> Lowerer<'a> {
    // ------------------------------------------------------------ data

    pub(super) fn load_data(&mut self) {
        let data_in = self.data_in;
        let mut values: Vec<Option<DataValue>> = vec![None; self.data.len()];
        let mut complete = true;
        if let Some(di) = data_in {
            // explicit sizes
            for s in self.sizes.clone() {
                if let Some(item) = di.file.items.get(&s.name) {
                    let v = item.value.clone();
                    if v.is_scalar()
                        && v.values[0] >= 0.0
                        && v.values[0].fract() == 0.0
                        && v.values[0] < 1e9
                    {
                        self.size_env
                            .values
                            .insert(s.name.clone(), (v.values[0] as usize, SizeOrigin::Explicit));
                    } else {
                        let span = data_span(di, item.loc);
                        self.data_diags.push(err(
                            "E0116",
                            format!("size `{}` must be a non-negative integer", s.name),
                            span,
                            format!("got {}", describe_value(&v)),
                        ));
                    }
                }
            }
            for (key, item) in &di.file.items {
                let known = self.data.iter().any(|d| &d.name == key)
                    || self.sizes.iter().any(|s| &s.name == key);
                if !known {
                    let names: Vec<&str> = self.data.iter().map(|d| d.name.as_str()).collect();
                    let mut d = Diagnostic::warning(
                        "W0152",
                        format!("`{key}` in {} is not declared by the model", di.file.path),
                        data_span(di, item.loc),
                        "not declared",
                    );
                    if let Some(s) = did_you_mean(key, names) {
                        d = d.with_help(format!("did you mean `{s}`?"));
                    }
                    self.data_diags.push(d);
                }
            }
        }
        #[allow(clippy::needless_range_loop)] // `self` is borrowed mutably in the body
        for k in 0..self.data.len() {
            let name = self.data[k].name.clone();
            let span = self.data[k].span;
            let from_file = data_in.and_then(|di| di.file.items.get(&name).map(|it| (di, it)));
            let value = match from_file {
                Some((_, it)) => Some(it.value.clone()),
                None => self.data[k].default.clone(),
            };
            let Some(value) = value else {
                complete = false;
                if let Some(di) = data_in {
                    let keys: Vec<&str> = di.file.items.keys().map(|s| s.as_str()).collect();
                    let mut d = err(
                        "E0109",
                        format!("data `{name}` is missing from {}", di.file.path),
                        span,
                        "declared here",
                    );
                    d = match did_you_mean(&name, keys) {
                        Some(s) => d.with_help(format!("the file has `{s}`; did you mean that?")),
                        None => d.with_help(format!(
                            "add \"{name}\": {} to the data file, or give a default with `= ...`",
                            example_shape(&self.data_dims[k])
                        )),
                    };
                    self.emit(d);
                }
                continue;
            };
            let dims = self.data_dims[k].clone();
            if let Err(m) = data::match_shape(&name, &dims, &value.shape, &mut self.size_env) {
                complete = false;
                let where_ = match from_file {
                    Some((di, it)) => {
                        format!("in {}:{}:{}", di.file.path, it.loc.line, it.loc.column)
                    }
                    None => "in the inline default".into(),
                };
                let mut d = err(
                    "E0110",
                    format!(
                        "data `{name}` has the wrong shape: expected {}, got {}",
                        m.expected, m.got
                    ),
                    span,
                    format!("declared as {name}{}", dims_text(&dims)),
                )
                .with_note(format!("the value is {where_}"));
                if let Some(n) = m.note {
                    d = d.with_note(n);
                }
                self.emit(d);
                continue;
            }
            values[k] = Some(value);
        }
        // sizes not determined
        let mut sizes = Vec::new();
        for s in self.sizes.clone() {
            match self.size_env.get(&s.name) {
                Some(n) => sizes.push(n),
                None => {
                    complete = false;
                    if data_in.is_some() {
                        self.emit(
                            err(
                                "E0116",
                                format!("size `{}` is not determined by the data", s.name),
                                s.span,
                                "used here",
                            )
                            .with_help(format!("add \"{}\": <number> to the data file", s.name)),
                        );
                    }
                    sizes.push(0);
                }
            }
        }
        if complete {
            self.instance = Some(Instance {
                sizes,
                data: values
                    .into_iter()
                    .map(|v| v.unwrap_or(DataValue::scalar(0.0)))
                    .collect(),
            });
        }
    }
}
