# common/transport — the only library that includes generated DDS types
