//! A message's layout as the compiler has it, for the layout tests (against numbers written by
//! hand) and the Python mirror's (against what Python prints).

use iceoryx2::prelude::ZeroCopySend;

/// The iceoryx2 type name of `T`.
pub fn type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: type_name only returns a constant string; the caller relies on no layout.
    unsafe { <T as ZeroCopySend>::type_name() }
}

/// The size of what `_` points to (a field, whose address is formed without a value).
pub fn size_of_pointee<T>(_: *const T) -> usize {
    core::mem::size_of::<T>()
}

/// `(field, offset, size)` of each listed field of `$ty`, in order, from the compiler; asserts
/// that they tile the struct (each starts where the one before ends, the last ends at its size),
/// so implicit padding or a field missing from the list fails the test.
macro_rules! fields {
    ($ty:ty, [$($field:ident),+ $(,)?]) => {{
        let value = core::mem::MaybeUninit::<$ty>::uninit();
        let fields = [$((
            stringify!($field),
            core::mem::offset_of!($ty, $field),
            // SAFETY: only the address of the field is formed (addr_of!), nothing is read.
            $crate::measure::size_of_pointee(unsafe {
                core::ptr::addr_of!((*value.as_ptr()).$field)
            }),
        )),+];
        let mut end = 0;
        let ty = stringify!($ty);
        for &(field, offset, size) in &fields {
            assert_eq!(offset, end, "implicit padding or a field not listed before {ty}::{field}");
            end = offset + size;
        }
        let size = core::mem::size_of::<$ty>();
        assert_eq!(end, size, "implicit padding or fields not listed at the end of {ty}");
        fields
    }};
}

pub(crate) use fields;
