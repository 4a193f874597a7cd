# services (added with the services issue)
