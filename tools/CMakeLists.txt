# offline tools; one folder per tool
