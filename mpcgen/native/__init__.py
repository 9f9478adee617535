"""Everything that compiles or runs C: one compile function with an object cache keyed by content
(:mod:`mpcgen.native.compile`)."""
