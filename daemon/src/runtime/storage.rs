//! Storage of demonstrations and skills: atomic writes, loading, moving corrupt files aside.
