# expect: the file is empty
# nothing else
