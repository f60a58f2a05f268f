//! Rows of any `Serialize` struct of scalar fields (the lap series' `Sample`) as columns, one
//! vector per field in the struct's order, named as serde names them: what the Python package
//! makes its NumPy arrays from, with no text in between. Numbers become f64 columns, booleans
//! bool columns; anything else (a string, a nested struct) is an error naming the field.

use serde::ser::{self, Impossible, Serialize, SerializeStruct, Serializer};

#[derive(Debug, PartialEq)]
pub enum Column {
    Numbers(Vec<f64>),
    Flags(Vec<bool>),
}

#[derive(Debug)]
pub struct Error(String);

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

impl ser::Error for Error {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Error(msg.to_string())
    }
}

/// The columns of `rows` (empty for no rows): (field name, values).
pub fn columns<T: Serialize>(rows: &[T]) -> Result<Vec<(&'static str, Column)>, Error> {
    let mut out: Vec<(&'static str, Column)> = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        row.serialize(RowSerializer { columns: &mut out, row: i, field: 0, capacity: rows.len() })?;
    }
    Ok(out)
}

struct RowSerializer<'a> {
    columns: &'a mut Vec<(&'static str, Column)>,
    row: usize,
    field: usize,
    capacity: usize,
}

/// A scalar field's value.
enum Scalar {
    Number(f64),
    Flag(bool),
}

struct ScalarSerializer;

fn not_scalar<T>(what: &str) -> Result<T, Error> {
    Err(Error(format!("a column holds numbers or booleans, not {what}")))
}

impl Serializer for ScalarSerializer {
    type Ok = Scalar;
    type Error = Error;
    type SerializeSeq = Impossible<Scalar, Error>;
    type SerializeTuple = Impossible<Scalar, Error>;
    type SerializeTupleStruct = Impossible<Scalar, Error>;
    type SerializeTupleVariant = Impossible<Scalar, Error>;
    type SerializeMap = Impossible<Scalar, Error>;
    type SerializeStruct = Impossible<Scalar, Error>;
    type SerializeStructVariant = Impossible<Scalar, Error>;

    fn serialize_bool(self, v: bool) -> Result<Scalar, Error> {
        Ok(Scalar::Flag(v))
    }
    fn serialize_i8(self, v: i8) -> Result<Scalar, Error> {
        Ok(Scalar::Number(v.into()))
    }
    fn serialize_i16(self, v: i16) -> Result<Scalar, Error> {
        Ok(Scalar::Number(v.into()))
    }
    fn serialize_i32(self, v: i32) -> Result<Scalar, Error> {
        Ok(Scalar::Number(v.into()))
    }
    fn serialize_i64(self, v: i64) -> Result<Scalar, Error> {
        Ok(Scalar::Number(v as f64))
    }
    fn serialize_u8(self, v: u8) -> Result<Scalar, Error> {
        Ok(Scalar::Number(v.into()))
    }
    fn serialize_u16(self, v: u16) -> Result<Scalar, Error> {
        Ok(Scalar::Number(v.into()))
    }
    fn serialize_u32(self, v: u32) -> Result<Scalar, Error> {
        Ok(Scalar::Number(v.into()))
    }
    fn serialize_u64(self, v: u64) -> Result<Scalar, Error> {
        Ok(Scalar::Number(v as f64))
    }
    fn serialize_f32(self, v: f32) -> Result<Scalar, Error> {
        Ok(Scalar::Number(v.into()))
    }
    fn serialize_f64(self, v: f64) -> Result<Scalar, Error> {
        Ok(Scalar::Number(v))
    }
    fn serialize_char(self, _: char) -> Result<Scalar, Error> {
        not_scalar("a character")
    }
    fn serialize_str(self, _: &str) -> Result<Scalar, Error> {
        not_scalar("a string")
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<Scalar, Error> {
        not_scalar("bytes")
    }
    fn serialize_none(self) -> Result<Scalar, Error> {
        Ok(Scalar::Number(f64::NAN))
    }
    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Result<Scalar, Error> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<Scalar, Error> {
        not_scalar("a unit")
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<Scalar, Error> {
        not_scalar("a unit struct")
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Result<Scalar, Error> {
        not_scalar("an enum")
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(self, _: &'static str, value: &T) -> Result<Scalar, Error> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(self, _: &'static str, _: u32, _: &'static str, _: &T) -> Result<Scalar, Error> {
        not_scalar("an enum")
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, Error> {
        not_scalar("a sequence")
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, Error> {
        not_scalar("a tuple")
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Self::SerializeTupleStruct, Error> {
        not_scalar("a tuple struct")
    }
    fn serialize_tuple_variant(self, _: &'static str, _: u32, _: &'static str, _: usize) -> Result<Self::SerializeTupleVariant, Error> {
        not_scalar("an enum")
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, Error> {
        not_scalar("a map")
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self::SerializeStruct, Error> {
        not_scalar("a struct")
    }
    fn serialize_struct_variant(self, _: &'static str, _: u32, _: &'static str, _: usize) -> Result<Self::SerializeStructVariant, Error> {
        not_scalar("an enum")
    }
}

impl SerializeStruct for RowSerializer<'_> {
    type Ok = ();
    type Error = Error;

    fn serialize_field<T: ?Sized + Serialize>(&mut self, key: &'static str, value: &T) -> Result<(), Error> {
        let value = value.serialize(ScalarSerializer).map_err(|e| Error(format!("field `{key}`: {e}")))?;
        if self.row == 0 {
            let column = match value {
                Scalar::Number(_) => Column::Numbers(Vec::with_capacity(self.capacity)),
                Scalar::Flag(_) => Column::Flags(Vec::with_capacity(self.capacity)),
            };
            self.columns.push((key, column));
        }
        match (self.columns.get_mut(self.field), value) {
            (Some((name, Column::Numbers(values))), Scalar::Number(v)) if *name == key => values.push(v),
            (Some((name, Column::Flags(values))), Scalar::Flag(v)) if *name == key => values.push(v),
            _ => return Err(Error(format!("row {}: field `{key}` does not fit the columns of the first row", self.row))),
        }
        self.field += 1;
        Ok(())
    }

    fn end(self) -> Result<(), Error> {
        if self.field != self.columns.len() {
            return Err(Error(format!("row {} has {} fields, the first row {}", self.row, self.field, self.columns.len())));
        }
        Ok(())
    }
}

/// Only structs are rows; the rest is refused by `not_row`.
impl<'a> Serializer for RowSerializer<'a> {
    type Ok = ();
    type Error = Error;
    type SerializeSeq = Impossible<(), Error>;
    type SerializeTuple = Impossible<(), Error>;
    type SerializeTupleStruct = Impossible<(), Error>;
    type SerializeTupleVariant = Impossible<(), Error>;
    type SerializeMap = Impossible<(), Error>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Impossible<(), Error>;

    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, Error> {
        Ok(self)
    }

    fn serialize_bool(self, _: bool) -> Result<(), Error> {
        not_row()
    }
    fn serialize_i8(self, _: i8) -> Result<(), Error> {
        not_row()
    }
    fn serialize_i16(self, _: i16) -> Result<(), Error> {
        not_row()
    }
    fn serialize_i32(self, _: i32) -> Result<(), Error> {
        not_row()
    }
    fn serialize_i64(self, _: i64) -> Result<(), Error> {
        not_row()
    }
    fn serialize_u8(self, _: u8) -> Result<(), Error> {
        not_row()
    }
    fn serialize_u16(self, _: u16) -> Result<(), Error> {
        not_row()
    }
    fn serialize_u32(self, _: u32) -> Result<(), Error> {
        not_row()
    }
    fn serialize_u64(self, _: u64) -> Result<(), Error> {
        not_row()
    }
    fn serialize_f32(self, _: f32) -> Result<(), Error> {
        not_row()
    }
    fn serialize_f64(self, _: f64) -> Result<(), Error> {
        not_row()
    }
    fn serialize_char(self, _: char) -> Result<(), Error> {
        not_row()
    }
    fn serialize_str(self, _: &str) -> Result<(), Error> {
        not_row()
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), Error> {
        not_row()
    }
    fn serialize_none(self) -> Result<(), Error> {
        not_row()
    }
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<(), Error> {
        not_row()
    }
    fn serialize_unit(self) -> Result<(), Error> {
        not_row()
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), Error> {
        not_row()
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Result<(), Error> {
        not_row()
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(self, _: &'static str, _: &T) -> Result<(), Error> {
        not_row()
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(self, _: &'static str, _: u32, _: &'static str, _: &T) -> Result<(), Error> {
        not_row()
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, Error> {
        not_row()
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, Error> {
        not_row()
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Self::SerializeTupleStruct, Error> {
        not_row()
    }
    fn serialize_tuple_variant(self, _: &'static str, _: u32, _: &'static str, _: usize) -> Result<Self::SerializeTupleVariant, Error> {
        not_row()
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, Error> {
        not_row()
    }
    fn serialize_struct_variant(self, _: &'static str, _: u32, _: &'static str, _: usize) -> Result<Self::SerializeStructVariant, Error> {
        not_row()
    }
}

fn not_row<T>() -> Result<T, Error> {
    Err(Error("a row is a struct of named scalar fields".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Serialize)]
    struct Row {
        t: f64,
        n: u32,
        on: bool,
    }

    #[test]
    fn rows_become_named_columns_in_field_order() {
        let rows = [Row { t: 0.5, n: 3, on: true }, Row { t: 1.0, n: 4, on: false }];
        let got = columns(&rows).unwrap();
        assert_eq!(
            got,
            vec![("t", Column::Numbers(vec![0.5, 1.0])), ("n", Column::Numbers(vec![3.0, 4.0])), ("on", Column::Flags(vec![true, false]))]
        );
        assert!(columns::<Row>(&[]).unwrap().is_empty());
    }

    #[test]
    fn a_field_that_is_no_scalar_is_named() {
        #[derive(serde::Serialize)]
        struct Named {
            label: &'static str,
        }
        let err = columns(&[Named { label: "x" }]).unwrap_err().to_string();
        assert!(err.contains("`label`") && err.contains("string"), "{err}");
    }
}
