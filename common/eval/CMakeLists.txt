# common/eval — see DESIGN.md. (Targets are added by the issue that implements this module.)
