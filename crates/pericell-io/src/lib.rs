//! Packing files, results, plots and VTK output.
