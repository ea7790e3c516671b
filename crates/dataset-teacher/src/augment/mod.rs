//! Augmentation of the base records: lexical (synonyms and two-parameter variants) and
//! structural (decorators chosen by code, applied by the teacher).

pub mod lexical;
pub mod run;
pub mod structural;
