from mammrl.bench import main

main()
