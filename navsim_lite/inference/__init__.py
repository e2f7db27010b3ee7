"""Running shipped agents without torch: their networks exported to ONNX (`export`), run on ONNX Runtime
(`onnx_runtime`) with the noise torch would have drawn (`noise`), behind `shipped.ShippedModelAgent`."""
