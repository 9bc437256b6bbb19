//! A message's layout written once: [`message!`] takes the fields in wire order and gives the
//! struct, its [`crate::Message`] (write, read with the finiteness checks) and its ROS 2
//! definition ([`crate::ros2::Ros2Schema`]), so the three cannot disagree.
//!
//! A field is `name: kind`, the kind one of `u8`, `u32`, `u64`, `bool`, `f64`, `string`,
//! `f64s<N>` (a fixed array, `float64[N]`) and `coded<T>` (an enum of the vocabulary as its
//! one-byte code, `uint8`); `[finite]` after it refuses a value that is not finite on read,
//! and `=> "# ...\n"` puts a comment above it in the definition. Every message starts with
//! `std_msgs/Header` (`stamp`, and the frame the message is given in). Messages whose layout
//! starts with a ROS 2 message or nests sequences of their own types (`RobotState`, `Wrench`,
//! `Obstacles`, `BodyCapsules`) spell theirs by hand beside their definitions in [`crate::ros2`].

/// The line that separates nested definitions in MCAP's `ros2msg` encoding.
macro_rules! sep {
    () => {
        "================================================================================\n"
    };
}

/// A definition: its parts, then `std_msgs/Header` and `builtin_interfaces/Time`, which every
/// message of the contract starts with.
macro_rules! with_header {
    ($($part:expr),+ $(,)?) => {
        concat!(
            $($part,)+
            sep!(),
            "MSG: std_msgs/Header\n",
            "builtin_interfaces/Time stamp\n",
            "string frame_id\n",
            sep!(),
            "MSG: builtin_interfaces/Time\n",
            "int32 sec\n",
            "uint32 nanosec\n"
        )
    };
}

/// The values of a field a finiteness check reads.
pub(crate) trait Floats {
    fn floats(&self) -> &[f64];
}

impl Floats for f64 {
    fn floats(&self) -> &[f64] {
        std::slice::from_ref(self)
    }
}

impl<const N: usize> Floats for [f64; N] {
    fn floats(&self) -> &[f64] {
        self
    }
}

/// A message of the contract from one table (see the module's documentation).
macro_rules! message {
    (
        $(#[$meta:meta])*
        pub struct $name:ident: $ty:literal / $version:literal, frame $frame:expr;
        ros2 $ros2:ident = $ros2_name:literal, $comment:literal;
        {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $kind:ident $(<$arg:tt>)? $([$check:ident])? $(=> $fc:literal)?
            ),* $(,)?
        }
        $(validate($m:ident) $validate:block)?
    ) => {
        $(#[$meta])*
        pub struct $name {
            pub stamp: $crate::Stamp,
            $(
                $(#[doc = $doc])*
                pub $field: message!(@ty $kind $(<$arg>)?),
            )*
        }

        impl $crate::Message for $name {
            const TYPE: &'static str = $ty;
            const VERSION: u16 = $version;
            const ROS2_PREFIX: Option<&'static str> = None;

            fn write(&self, w: &mut $crate::cdr::Writer<'_>) {
                $crate::messages::write_header(w, &self.stamp, $frame);
                $( message!(@write w, self.$field, $kind); )*
            }

            fn read(
                r: &mut $crate::cdr::Reader<'_>,
            ) -> Result<Self, $crate::DecodeError> {
                let m = $name {
                    stamp: $crate::messages::read_header(r)?,
                    $( $field: message!(@read r, $field, $kind), )*
                };
                $( message!(@check m, $field $(, $check)?); )*
                $(
                    let $m = &m;
                    $validate
                )?
                Ok(m)
            }
        }

        #[doc = concat!("`", $ty, "/", $version, "`.")]
        pub const $ros2: $crate::ros2::Ros2Schema = $crate::ros2::Ros2Schema {
            name: $ros2_name,
            definition: with_header!(
                "# ", $ty, "/", $version, $comment, "\n",
                "std_msgs/Header header\n",
                $( $($fc,)? message!(@ros2 $kind $(<$arg>)?), " ", stringify!($field), "\n", )*
            ),
        };
    };

    (@ty u8) => { u8 };
    (@ty u32) => { u32 };
    (@ty u64) => { u64 };
    (@ty bool) => { bool };
    (@ty f64) => { f64 };
    (@ty string) => { String };
    (@ty f64s<$n:tt>) => { [f64; $n] };
    (@ty coded<$t:tt>) => { $t };

    (@write $w:ident, $v:expr, string) => { $w.str(&$v) };
    (@write $w:ident, $v:expr, f64s) => { $w.f64s(&$v) };
    (@write $w:ident, $v:expr, coded) => { $w.u8(twin_types::Coded::code($v)) };
    (@write $w:ident, $v:expr, $kind:ident) => { $w.$kind($v) };

    (@read $r:ident, $f:ident, string) => { $r.str()?.to_string() };
    (@read $r:ident, $f:ident, f64s) => { $r.f64s()? };
    (@read $r:ident, $f:ident, coded) => {
        $crate::messages::read_coded($r, stringify!($f))?
    };
    (@read $r:ident, $f:ident, $kind:ident) => { $r.$kind()? };

    (@check $m:ident, $f:ident, finite) => {
        $crate::messages::check_finite(
            <Self as $crate::Message>::TYPE,
            stringify!($f),
            $crate::layout::Floats::floats(&$m.$f),
        )?
    };
    (@check $m:ident, $f:ident) => {};

    (@ros2 u8) => { "uint8" };
    (@ros2 u32) => { "uint32" };
    (@ros2 u64) => { "uint64" };
    (@ros2 bool) => { "bool" };
    (@ros2 f64) => { "float64" };
    (@ros2 string) => { "string" };
    (@ros2 f64s<$n:tt>) => { concat!("float64[", $n, "]") };
    (@ros2 coded<$t:tt>) => { "uint8" };
}
