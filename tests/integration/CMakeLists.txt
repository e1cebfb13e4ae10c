# Tests that run whole commands or many episodes; selected with `ctest -L integration`.
